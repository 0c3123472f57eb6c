"""The import layering and interface rules of iorac_mj (and experiments/), read from the source (AST only:
nothing is imported, so lazy imports inside functions count like the others).

* robots, dynamics, estimation and control never import ``iorac_mj.sim``,
  ``iorac_mj.scenarios``, ``iorac_mj.studies`` or ``experiments`` (data flows robots → dynamics →
  estimation/control → sim → scenarios → logs → studies, envs, bench → experiments, never back);
* the environments and the benchmark (``iorac_mj.envs``, ``iorac_mj.bench``; not the sweep,
  which runs each experiment's own pipeline) never import ``iorac_mj.studies`` or
  ``experiments``: they build their
  runs from ``iorac_mj.scenarios``, which imports none of the layers above it, and which the
  runner (``iorac_mj.sim``) does not import;
* dynamics imports none of robots, control and estimation;
* no module imports or reads another project module's private (``_underscore``) names:
  ``from iorac_mj.x import _y``, ``x._y`` with ``x`` a project module; a private module
  (``iorac_mj.envs._tracking``) may be imported from inside its own package only;
* no private attribute read on another object: ``obj._x`` only with ``obj`` = ``self`` /
  ``cls`` (the issue's ``chain._pts`` read by dynamics/adaptive.py); third-party private
  names the code must use are listed in ``THIRD_PARTY_PRIVATE``;
* no ``getattr`` / ``hasattr`` / ``setattr`` with the name of a member of an interface
  protocol (iorac_mj/interfaces.py, iorac_mj/dynamics/reduced.py): optional capabilities
  are declared on the protocol, not probed.

Each rule is also run on small sources that break it, so the checks can fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "iorac_mj"
PROTOCOL_FILES = (PACKAGE / "interfaces.py", PACKAGE / "dynamics" / "reduced.py")

LOWER_LAYERS = ("iorac_mj.robots", "iorac_mj.dynamics", "iorac_mj.estimation", "iorac_mj.control")
UPPER = ("iorac_mj.sim", "iorac_mj.scenarios", "iorac_mj.studies", "experiments")
#: the surfaces above the scenarios: they build their runs from iorac_mj.scenarios, never
#: from the experiments' studies (the sweep, which runs each experiment through its own
#: pipeline, may import them)
SURFACES = ("iorac_mj.envs", "iorac_mj.bench")
SWEEP = "iorac_mj.bench.sweep"
#: what the scenario layer sits below
ABOVE_SCENARIOS = (
    "iorac_mj.studies",
    "iorac_mj.envs",
    "iorac_mj.bench",
    "iorac_mj.sweep",
    "experiments",
)
NOT_FROM_DYNAMICS = ("iorac_mj.robots", "iorac_mj.control", "iorac_mj.estimation")
PROBES = ("getattr", "hasattr", "setattr")
# private members of other libraries' objects the code has to read (protobuf's message
# class behind a descriptor, iorac_mj/logs/recorder.py)
THIRD_PARTY_PRIVATE = {"_concrete_class"}


def module_name(path: Path) -> str:
    """Dotted name of a project file (``iorac_mj/robots/tawe/__init__.py`` → ``iorac_mj.robots.tawe``)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_files() -> dict[str, Path]:
    """Every module of iorac_mj/ and experiments/, by dotted name."""
    files = sorted(PACKAGE.rglob("*.py")) + sorted((ROOT / "experiments").glob("*.py"))
    return {module_name(p): p for p in files}


MODULES = project_files()


def within(name: str, prefixes: tuple[str, ...]) -> bool:
    """``name`` is one of ``prefixes`` or a module below one of them."""
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def is_package(module: str, modules) -> bool:
    return any(m.startswith(module + ".") for m in modules)


def protocol_members(sources: list[str]) -> set[str]:
    """Public methods and declared attributes of the ``Protocol`` classes in ``sources``."""
    members: set[str] = set()
    for source in sources:
        for node in ast.walk(ast.parse(source)):
            if not isinstance(node, ast.ClassDef):
                continue
            if not any(ast.unparse(base).split(".")[-1] == "Protocol" for base in node.bases):
                continue
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    members.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    members.add(item.target.id)
    return {m for m in members if not m.startswith("_")}


def _resolve_from(importer: str, node: ast.ImportFrom, modules) -> str:
    """The absolute module of a ``from … import`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    # a package's own name is its __init__: one level fewer to strip
    strip = node.level - 1 if is_package(importer, modules) else node.level
    base = base[: len(base) - strip]
    return ".".join(base + ([node.module] if node.module else []))


def check_module(importer: str, source: str, modules, interface_members: set[str]) -> list[str]:
    """Every rule broken by ``source`` (the module ``importer``), as ``"line: message"``.

    ``modules``: the dotted names of the project modules (to tell a module from a name
    defined in a module)."""
    problems: list[str] = []
    tree = ast.parse(source)

    def imported(line: int, target: str) -> None:
        if within(importer, LOWER_LAYERS) and within(target, UPPER):
            problems.append(
                f"{line}: {importer} imports {target} (upward: robots/dynamics/estimation/control)"
            )
        if (
            within(importer, SURFACES)
            and importer != SWEEP
            and within(target, ("iorac_mj.studies", "experiments"))
        ):
            problems.append(f"{line}: {importer} imports {target} (the surfaces build runs from scenarios)")
        if within(importer, ("iorac_mj.scenarios",)) and within(target, ABOVE_SCENARIOS):
            problems.append(f"{line}: {importer} imports {target} (upward: scenarios)")
        if within(importer, ("iorac_mj.sim",)) and within(target, ("iorac_mj.scenarios",)):
            problems.append(f"{line}: {importer} imports {target} (the runner runs any scenario)")
        if within(importer, ("iorac_mj.dynamics",)) and within(target, NOT_FROM_DYNAMICS):
            problems.append(
                f"{line}: {importer} imports {target} (dynamics imports no robot/control/estimation)"
            )
        parts = target.split(".")
        for k, part in enumerate(parts):
            if is_private(part) and target in modules:
                owner = ".".join(parts[:k])
                if not within(importer, (owner,)):
                    problems.append(
                        f"{line}: {importer} imports the private module {target} from outside {owner}"
                    )
                break

    # local names bound to project modules, for the `module._name` check
    aliases: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                imported(node.lineno, alias.name)
                if alias.asname:
                    aliases[alias.asname] = alias.name
                else:
                    top = alias.name.split(".")[0]
                    aliases[top] = top
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(importer, node, modules)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                if full in modules:
                    imported(node.lineno, full)
                    aliases[alias.asname or alias.name] = full
                    continue
                imported(node.lineno, base)
                if is_private(alias.name) and base in modules and base != importer:
                    problems.append(f"{node.lineno}: {importer} imports the private name {base}.{alias.name}")

    def dotted(node: ast.expr) -> str | None:
        """The module a ``Name`` / ``Attribute`` chain stands for, if it is a project module."""
        if isinstance(node, ast.Name):
            return aliases.get(node.id)
        if isinstance(node, ast.Attribute):
            base = dotted(node.value)
            if base is not None and f"{base}.{node.attr}" in modules:
                return f"{base}.{node.attr}"
        return None

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            base = dotted(node.value)
            if base is not None and base in modules and base != importer:
                full = f"{base}.{node.attr}"
                if full in modules:
                    imported(node.lineno, full)
                else:
                    problems.append(f"{node.lineno}: {importer} reads the private name {full}")
            elif (
                base is None
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
                and node.attr not in THIRD_PARTY_PRIVATE
            ):
                problems.append(
                    f"{node.lineno}: {importer} reads the private member {ast.unparse(node)} of another object"
                )
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in PROBES
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and node.args[1].value in interface_members
        ):
            problems.append(
                f"{node.lineno}: {importer} probes the interface member {node.args[1].value!r} with "
                f"{node.func.id} (declare it on the protocol)"
            )
    return problems


INTERFACE_MEMBERS = protocol_members([p.read_text() for p in PROTOCOL_FILES])


def test_the_protocol_members_are_found():
    """The member list the probe check uses holds the protocols' methods and attributes."""
    expected = {"measure", "apply", "step", "compute", "record", "observe", "control_terms"}
    expected |= {"input_matrix", "jacobian_into", "coriolis_matrix", "parameter_names", "path"}
    assert expected <= INTERFACE_MEMBERS


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_follows_the_layering(name):
    problems = check_module(name, MODULES[name].read_text(), MODULES, INTERFACE_MEMBERS)
    assert not problems, f"{MODULES[name].relative_to(ROOT)}:\n" + "\n".join(problems)


# ---------------------------------------------------------------------------------------
# The checks catch what they look for
# ---------------------------------------------------------------------------------------
FAKE_MODULES = set(MODULES) | {"iorac_mj.dynamics.chain", "iorac_mj.envs._tracking"}
BROKEN = {
    "upward import": ("iorac_mj.robots.wam.plant", "from iorac_mj.sim import Measurement"),
    "upward module import": ("iorac_mj.control.pid", "import iorac_mj.studies.base as base"),
    "upward package import": ("iorac_mj.estimation.wki", "from iorac_mj import sim"),
    "lazy upward import": ("iorac_mj.dynamics.chain", "def f():\n    from experiments import arm4d_link4"),
    "dynamics imports a robot": ("iorac_mj.dynamics.reduced", "from iorac_mj.robots.tawe import wrist"),
    "dynamics imports control": ("iorac_mj.dynamics.adaptive", "import iorac_mj.control.iorac"),
    "private name imported": ("iorac_mj.dynamics.adaptive", "from iorac_mj.dynamics.chain import _world"),
    "private name read": ("iorac_mj.studies.wam", "from iorac_mj.control import pid\nx = pid._gains"),
    "private name read by path": (
        "iorac_mj.studies.wam",
        "import iorac_mj.control.pid\nx = iorac_mj.control.pid._k",
    ),
    "private module from outside": (
        "iorac_mj.studies.wam",
        "from iorac_mj.envs._tracking import TrackReference",
    ),
    "private module attribute": ("iorac_mj.studies.wam", "from iorac_mj import envs\nx = envs._tracking"),
    "private member of another object": (
        "iorac_mj.dynamics.adaptive",
        "def f(chain):\n    return chain._pts",
    ),
    "getattr probe": ("iorac_mj.sim", "f = getattr(model, 'control_terms', None)"),
    "environment imports a study": (
        "iorac_mj.envs.tawe",
        "def f():\n    from iorac_mj.studies import tawe",
    ),
    "benchmark imports a study": (
        "iorac_mj.bench.tasks",
        "from iorac_mj.studies.wam import make_controller",
    ),
    "benchmark command imports a study": ("iorac_mj.bench", "import iorac_mj.studies.tawe"),
    "scenario imports a study": ("iorac_mj.scenarios.arm4d", "from iorac_mj.studies.base import Study"),
    "scenario imports an environment": ("iorac_mj.scenarios.tawe", "from iorac_mj import envs"),
    "runner imports a scenario": ("iorac_mj.sim", "from iorac_mj.scenarios.core import Scenario"),
    "control imports a scenario": ("iorac_mj.control.iorac", "from iorac_mj.scenarios import arm4d"),
    "hasattr probe": ("iorac_mj.studies.tawe", "ok = hasattr(chain, 'jacobian_into')"),
    "setattr from outside": ("iorac_mj.studies.base", "setattr(recorder, 'path', None)"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_each_rule_catches_a_violation(case):
    importer, source = BROKEN[case]
    assert check_module(importer, source, FAKE_MODULES, INTERFACE_MEMBERS), case


def test_allowed_patterns_pass():
    allowed = [
        ("iorac_mj.sim", "from iorac_mj.robots import tawe\nfrom iorac_mj.interfaces import Measurement"),
        (
            "iorac_mj.dynamics.adaptive",
            "from iorac_mj.dynamics.chain import ChainDynamics\nimport numpy as _np",
        ),
        ("iorac_mj.envs.wam", "from iorac_mj.envs._tracking import TrackReference"),
        ("iorac_mj.dynamics.chain", "def f(self):\n    return self._pts, getattr(self, 'name')"),
        ("iorac_mj.robots.tawe.plant", "import datetime as _dt\nx = _dt.datetime"),
        ("iorac_mj.envs.arm4d", "from iorac_mj.scenarios import arm4d"),
        ("iorac_mj.bench.sweep", "from iorac_mj.studies.base import study_main"),
        ("iorac_mj.studies.arm4d", "from iorac_mj.scenarios.arm4d import Arm4DConfig"),
        ("iorac_mj.scenarios.core", "from iorac_mj.sim import simulate"),
    ]
    for importer, source in allowed:
        assert check_module(importer, source, FAKE_MODULES, INTERFACE_MEMBERS) == [], source
