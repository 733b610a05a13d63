"""The package graph: dependencies point down, no import circles, manifests declare every import.

    common ← sim ← control, trajectory ← recording ← experiments ← bringup

(docs/architecture.md, "Packages"). Read from the source with ``ast``: every ``import``,
also those inside functions and relative ones (``from .reference import Route``), counts.
"""

from __future__ import annotations

import ast
import re
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from repo_paths import REPO, SRC

# Level of each package; a package may import only packages of a lower level (or its own).
# The simulator, the controllers and the recording stand side by side on common: a controller taken
# onto a real vehicle brings no simulator (its model of the vehicle, the mixer and the timing are
# rfpid_common's), and neither needs the recorder.
LEVEL = {"rfpid_common": 0, "rfpid_sim": 1, "rfpid_control": 1, "rfpid_recording": 1, "rfpid_trajectory": 2,
         "rfpid_experiments": 3, "rfpid_bringup": 4}

# Import name → the key a package.xml declares for it (ROS package or rosdep key).
ROSDEP_KEYS = {"numpy": "python3-numpy", "numba": "python3-numba", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "mpl_toolkits": "python3-matplotlib", "tqdm": "python3-tqdm",
               "zstandard": "python3-zstandard",
               "mcap": "python3-mcap", "mcap_ros2": "python3-mcap-ros2-support", "scipy": "python3-scipy",
               "optuna": "python3-optuna", "dask": "python3-dask", "distributed": "python3-distributed",
               "foxglove": "python3-foxglove-sdk-pip"}   # no Debian package: rosdep's pip key
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "ament_index_python", "builtin_interfaces", "std_msgs", "std_srvs",
                "geometry_msgs", "nav_msgs", "sensor_msgs", "rosgraph_msgs", "trajectory_msgs", "visualization_msgs",
                "launch", "launch_ros"}


def packages(src: Path = SRC) -> list[str]:
    return sorted(p.name for p in src.iterdir() if (p / "package.xml").exists())


def module_files(pkg: str, src: Path = SRC) -> dict[str, Path]:
    """``{dotted module name: file}`` of a package's Python modules (launch files included)."""
    out = {f"{pkg}.{f.stem}": f for f in (src / pkg / pkg).glob("*.py") if f.stem != "__init__"}
    out.update({f"{pkg}.launch.{f.name}": f for f in (src / pkg / "launch").glob("*.py")})
    return out


def imports_of(path: Path, module: str = "") -> set[str]:
    """Absolute module names ``path`` imports (``from a.b import c`` gives ``a.b`` and ``a.b.c``).

    A relative import is resolved against ``module``, the dotted name of ``path``'s module:
    in ``pkg.routes``, ``from .figure8 import X`` gives ``pkg.figure8`` and ``pkg.figure8.X``,
    ``from . import saddle`` gives ``pkg`` and ``pkg.saddle``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = module.split(".")[:-node.level]
                if not parts:
                    raise ValueError(f"{path}: a relative import beyond the top of {module!r}")
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module
            names.add(base)
            names |= {f"{base}.{a.name}" for a in node.names}
    return names


def module_imports(src: Path = SRC) -> dict[str, tuple[Path, set[str]]]:
    """``{module: (file, the modules and names it imports)}`` of every package under ``src``."""
    return {m: (p, imports_of(p, m)) for pkg in packages(src) for m, p in module_files(pkg, src).items()}


def import_circles(src: Path = SRC) -> list[str]:
    """Every circle of module imports under ``src``, as ``a -> b -> a`` (depth-first)."""
    imports = module_imports(src)
    edges = {m: {n for n in names if n in imports and n != m} for m, (_, names) in imports.items()}
    state: dict[str, int] = {}
    circles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for n in sorted(edges[m]):
            if state.get(n) == 1:
                circles.append(" -> ".join(stack[stack.index(n):] + [n]) if n in stack else f"{m} -> {n}")
            elif n not in state:
                visit(n, stack + [n])
        state[m] = 2

    for m in sorted(imports):
        if m not in state:
            visit(m, [m])
    return circles


def exec_depends(pkg: str) -> set[str]:
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    return {e.text.strip() for e in root if e.tag in ("exec_depend", "depend")}


def test_every_package_is_placed_in_the_graph():
    assert set(packages()) == set(LEVEL)


@pytest.mark.parametrize("pkg", sorted(LEVEL))
def test_no_package_imports_one_above_it(pkg):
    upward = []
    for module, path in module_files(pkg).items():
        for name in imports_of(path, module):
            top = name.split(".")[0]
            if top in LEVEL and top != pkg and LEVEL[top] >= LEVEL[pkg]:
                upward.append(f"{module} imports {name}")
    assert not upward


def test_no_import_circle_between_modules():
    assert not import_circles()


def test_the_graph_checker_sees_an_upward_import(tmp_path):
    """The checker itself: an inverted import is found (so the tests above can fail)."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from rfpid_bringup.cli import main\n")
    assert "rfpid_bringup.cli" in imports_of(bad)


def test_relative_imports_are_resolved_against_the_module(tmp_path):
    mod = tmp_path / "routes.py"
    mod.write_text("from . import saddle, stop\nfrom .figure8 import Figure8Route\n"
                   "def f():\n    from ..rfpid_sim import wind\n")
    assert imports_of(mod, "pkg.sub.routes") >= {"pkg.sub", "pkg.sub.saddle", "pkg.sub.stop", "pkg.sub.figure8",
                                                 "pkg.sub.figure8.Figure8Route", "pkg.rfpid_sim.wind"}
    with pytest.raises(ValueError, match="beyond the top"):
        imports_of(mod, "routes")


def test_the_circle_checker_sees_a_circle_through_relative_imports(tmp_path):
    """A planted circle in a copy of src/: figure8 imports routes (relative, inside a function),
    which already imports figure8 (relative). The real tree has none; the copy has exactly it."""
    copy = tmp_path / "src"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    figure8 = copy / "rfpid_trajectory" / "rfpid_trajectory" / "figure8.py"
    figure8.write_text(figure8.read_text() + "\n\ndef _planted():\n    from .routes import make_route\n")
    circles = import_circles(copy)
    assert len(circles) == 1, circles
    assert set(circles[0].split(" -> ")) == {"rfpid_trajectory.figure8", "rfpid_trajectory.routes"}, circles


@pytest.mark.parametrize("pkg", sorted(LEVEL))
def test_package_xml_declares_every_import(pkg):
    declared = exec_depends(pkg)
    missing = []
    for module, path in module_files(pkg).items():
        for name in imports_of(path, module):
            top = name.split(".")[0]
            if top in sys.stdlib_module_names or top == pkg:
                continue
            key = ROSDEP_KEYS.get(top, top)
            if top not in LEVEL and top not in ROS_PACKAGES and top not in ROSDEP_KEYS:
                missing.append(f"{module}: import {top} has no known package key (add it to this test's tables)")
            elif key not in declared:
                missing.append(f"{module}: import {top} needs <exec_depend>{key}</exec_depend>")
    assert not sorted(set(missing))


def test_bringup_declares_the_packages_whose_executables_it_starts():
    from rfpid_bringup.graph_description import EXECUTABLES

    assert {e.package for e in EXECUTABLES.values()} - {"rfpid_bringup"} <= exec_depends("rfpid_bringup")


@pytest.mark.parametrize("pkg", sorted(LEVEL))
def test_each_package_says_in_one_sentence_what_lives_there(pkg):
    description = ET.parse(SRC / pkg / "package.xml").getroot().findtext("description").strip()
    assert description and "\n" not in description and not re.search(r"\.\s+[A-Z]", description)


# The rclpy side: nodes and the tools that are nodes (docs/architecture.md, "Layers"). Every
# other module is core and must not import rclpy, not even inside a function.
RCLPY_MODULES = {"rfpid_common.ros_node_support", "rfpid_recording.recorder_node", "rfpid_recording.bag_replay",
                 "rfpid_bringup.launcher", "rfpid_bringup.flight_monitor", "rfpid_bringup.cli_bags"}


def test_core_modules_import_no_rclpy():
    offenders = []
    for pkg in packages():
        for module, path in module_files(pkg).items():
            if module.endswith("_node") or module in RCLPY_MODULES or ".launch." in module:
                continue
            if any(name.split(".")[0] == "rclpy" for name in imports_of(path, module)):
                offenders.append(module)
    assert not offenders


# ----------------------------------------------------------------------------- where each module's tests are
TEST_DIR = REPO / "test"
ARCHITECTURE = REPO / "docs" / "architecture.md"


def modules_tested_elsewhere() -> dict[str, list[str]]:
    """``{module: [test files]}`` of docs/architecture.md's table "Modules tested in other files"."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    table = text[text.index("### Modules tested in other files"):]
    rows = re.findall(r"^\| `([\w.]+)` \| (.+) \|$", table, re.M)
    return {module: re.findall(r"`(test/[\w/]+\.py)`", files) for module, files in rows}


def own_test_file(module: str) -> Path:
    pkg, _, name = module.partition(".")
    return TEST_DIR / pkg / f"test_{name}.py"


def test_every_module_has_its_test_file_or_says_where_its_tests_are():
    listed = modules_tested_elsewhere()
    modules = [m for pkg in packages() for m in module_files(pkg)]
    missing = [m for m in modules if not own_test_file(m).exists() and m not in listed]
    assert not missing, f"give these a test/<package>/test_<module>.py or a row in {ARCHITECTURE.name}: {missing}"
    stale = [m for m in listed if m not in modules or own_test_file(m).exists()]
    assert not stale, f"rows of modules that are gone or have their own test file now: {stale}"
    for module, files in listed.items():
        assert files and all((REPO / f).is_file() for f in files), (module, files)


def test_test_files_sit_in_a_package_folder_graph_or_support():
    allowed = set(LEVEL) | {"graph", "support", "examples"}   # examples: the example packages' own suites, run
    misplaced = [str(p.relative_to(TEST_DIR)) for p in TEST_DIR.rglob("test_*.py")
                 if p.parent != TEST_DIR and p.relative_to(TEST_DIR).parts[0] not in allowed]
    assert not misplaced
    assert sorted(p.name for p in TEST_DIR.glob("test_*.py")) == ["test_layout.py", "test_workspace_build.py"]


# ------------------------------------------------------------------ the documents stay current
def architecture_package_table() -> dict[str, list[str]]:
    """``{package: [module names]}`` of docs/architecture.md's table of packages (its "modules" column)."""
    rows = re.findall(r"^\| `(rfpid_\w+)` \| [^|]+ \| ([^|]+) \|$", ARCHITECTURE.read_text(encoding="utf-8"), re.M)
    return {pkg: re.findall(r"`(\w+)`", modules.split(";")[0]) for pkg, modules in rows}


def test_the_architecture_document_names_every_module_in_its_package_table_and_no_other():
    table = architecture_package_table()
    assert sorted(table) == packages()
    for pkg in packages():
        actual = sorted(m.split(".", 1)[1] for m in module_files(pkg) if ".launch." not in m)
        named = table[pkg]
        assert len(named) == len(set(named)), f"{pkg}: a module named twice in the package table"
        missing, gone = sorted(set(actual) - set(named)), sorted(set(named) - set(actual))
        assert not missing, f"docs/architecture.md's package table does not name {pkg}'s modules {missing}"
        assert not gone, f"docs/architecture.md's package table names {pkg} modules that do not exist: {gone}"


DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md")), REPO / "examples" / "rfpid_example_controller"
             / "README.md"]


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, backticks and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return text.replace(" ", "-")


def anchors(document: Path) -> set[str]:
    """Every heading anchor of a Markdown file (outside code blocks), with GitHub's -1, -2 for repeats."""
    seen: dict[str, int] = {}
    out = set()
    fenced = False
    for line in document.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and line.startswith("#"):
            anchor = github_anchor(line.lstrip("#"))
            n = seen.get(anchor, 0)
            seen[anchor] = n + 1
            out.add(anchor if n == 0 else f"{anchor}-{n}")
    return out


def test_github_anchor_matches_githubs_rules_on_hand_made_headings():
    assert github_anchor(" The `rfpid` command") == "the-rfpid-command"
    assert github_anchor("Where the paper is silent or wrong — what we chose") == \
        "where-the-paper-is-silent-or-wrong--what-we-chose"
    assert github_anchor("Results (headless, 30 paired seeds)") == "results-headless-30-paired-seeds"


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_link_of_the_documents_reaches_a_file_and_an_anchor(document):
    """Relative links (and images) name files that exist; a ``#anchor`` names a heading of that file."""
    text = re.sub(r"```.*?```", "", document.read_text(encoding="utf-8"), flags=re.S)
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):   # https:, mailto:: not checked offline
            continue
        path, _, anchor = target.partition("#")
        file = (document.parent / path).resolve() if path else document
        if not file.exists():
            broken.append(f"{target}: no file {file.relative_to(REPO) if file.is_relative_to(REPO) else file}")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            broken.append(f"{target}: no heading #{anchor} in {file.relative_to(REPO)}")
    assert not broken, broken


def test_the_readme_stays_short_and_says_nothing_of_how_the_project_was_made():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 200
    for document in DOCUMENTS:
        text = document.read_text(encoding="utf-8")
        assert not re.search(r"\bissue[s']?\b|#\d\d\b", text, re.I), f"{document.name} refers to issues"


def imported_modules(file: Path) -> set[str]:
    """Every module ``file`` imports by absolute name (imports inside functions count)."""
    tree = ast.parse(file.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
            out.update(f"{node.module}.{alias.name}" for alias in node.names)
    return out


def test_the_launcher_and_the_launch_file_take_the_flight_set_up_without_the_headless_loop():
    """They start the node graph from rfpid_experiments.flight_setup; the headless loop is another engine."""
    for module in ("rfpid_bringup.launcher", "rfpid_bringup.graph_description", "rfpid_bringup.launch.rfpid.launch.py"):
        file = module_files("rfpid_bringup")[module]
        imported = imported_modules(file)
        assert "rfpid_experiments.flight_setup" in imported or module == "rfpid_bringup.graph_description", module
        assert not any(m.startswith("rfpid_experiments.headless_run") for m in imported), module


def test_no_controller_module_imports_the_simulator():
    """A controller taken onto a real vehicle brings no simulator: its model of the vehicle is rfpid_common's."""
    offenders = [m for m, file in module_files("rfpid_control").items()
                 if any(i == "rfpid_sim" or i.startswith("rfpid_sim.") for i in imported_modules(file))]
    assert not offenders


MAX_FUNCTION_LINES = 100


def test_no_function_in_src_is_longer_than_a_screenful():
    """Glue like the core: a long function is split into named steps."""
    long = []
    for pkg in packages():
        for module, file in module_files(pkg).items():
            for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = node.end_lineno - node.lineno + 1
                    if lines > MAX_FUNCTION_LINES:
                        long.append(f"{module}.{node.name}: {lines} lines")
    assert not long, long


def test_no_private_name_is_imported_from_another_module():
    """A name with a leading underscore belongs to its module; another module that needs it needs a public name."""
    found = []
    for pkg in packages():
        for module, file in module_files(pkg).items():
            for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("rfpid_")):
                    found += [f"{module}: {alias.name} from {'.' * node.level}{node.module or ''}"
                              for alias in node.names if alias.name.startswith("_") and alias.name != "__version__"]
    assert not found, found
