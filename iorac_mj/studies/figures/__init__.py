"""The experiments' figures, one module per study (PNG files in ``<out>/figures``)."""
