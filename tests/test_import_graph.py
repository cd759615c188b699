"""The package's import graph, read from the code (ast: module-level AND function-level imports,
TYPE_CHECKING ones too): no import circle, and no arrow from a lower floor up to a higher one.

The floors, ground first: a module may import its own floor and those below; a circle is refused
on every floor. A module's floor is that of the longest name in FLOORS it falls under
("scenes.gallery" before "scenes"), and a package's command-line module (`*.cli`) is a front end,
on the command line's floor. Every module of the package must be on one: a new top-level module
or package fails here until it is given a floor.
"""

from __future__ import annotations

import ast
from fnmatch import fnmatch
from functools import lru_cache
from pathlib import Path

PACKAGE = "vlmnav_app"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

FLOORS: tuple[tuple[str, ...], ...] = (
    # 0: shared types, errors, numbers and small helpers that import nothing of the package above
    ("types", "errors", "defaults", "jsonsafe", "jsonl", "plugins", "stop_signals", "csv_cells", "terminal",
     "utf8_text", "file_schema"),
    # 1: the VLM backends behind vlm.protocol (the method asks its backend through that protocol;
    #    the oracle is handed its ground truth at run time, it imports no simulator)
    ("vlm",),
    # 2: the pure method; the scene format
    ("method", "scenes"),
    # 3: the simulator; the scene gallery, which renders scenes through it (docs/gallery)
    ("sim", "scenes.gallery"),
    # 4: the core under every front end
    ("core",),
    # 5: the headless front ends and the Gymnasium env
    ("runner", "evaluation", "lab", "gym_env"),
    # 6: the web shell under every browser front end: serving, access, the GUI guard, safe text,
    #    the scene view, the session host, viser's internals (web/)
    ("web",),
    # 7: the lab's browser part, the console's teaching tabs (drawn by the console, over web/)
    ("lab.ui",),
    # 8: the browser front ends
    ("replay", "studies", "console"),
    # 9: what tests use to drive the front ends: headless Chromium, a console in a subprocess
    ("testing",),
    # 10: the benchmarks and the docs' screenshots, which drive the front ends (and testing/'s browser)
    ("bench",),
    # 11: the command line
    ("cli", "__main__"),
)
FLOOR_OF = {part: level for level, parts in enumerate(FLOORS) for part in parts}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(current: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = current.split(".") if is_package else current.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


@lru_cache(maxsize=1)
def modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(ROOT.rglob("*.py"))}


def imports_of(name: str) -> set[str]:
    path = modules()[name]
    return targets(ast.parse(path.read_text(), str(path)), name, path.name == "__init__.py", set(modules()))


def targets(tree: ast.AST, name: str, is_package: bool, known: set[str]) -> set[str]:
    """The package's modules that module `name` imports anywhere in its tree, functions included
    ("from .x import y" is an arrow to x.y when that is a module, else to x), and those named by
    a literal in `__import__("...")` or `importlib.import_module("...")`."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _imported_by_call(node):
            targets = [_imported_by_call(node)]
        elif isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(name, is_package, node)
            targets = [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # "import vlmnav_app.sim.env" -> the module
                target = target.rpartition(".")[0]
            if target.startswith(PACKAGE + ".") and target != name:
                found.add(target)
    return found


def _imported_by_call(node: ast.Call) -> str | None:
    func = node.func
    called = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""
    if called in ("__import__", "import_module") and node.args and isinstance(node.args[0], ast.Constant) \
            and isinstance(node.args[0].value, str) and not node.args[0].value.startswith("."):
        return node.args[0].value
    return None


@lru_cache(maxsize=1)
def graph() -> dict[str, set[str]]:
    return {name: imports_of(name) for name in modules()}


def floor(name: str) -> int | None:
    parts = name.split(".")[1:]
    if not parts:
        return -1  # the package's own __init__: ground
    if len(parts) > 1 and parts[-1] == "cli":
        return FLOOR_OF["cli"]
    for end in range(len(parts), 0, -1):
        level = FLOOR_OF.get(".".join(parts[:end]))
        if level is not None:
            return level
    return None


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan's, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_every_module_has_a_floor():
    assert [name for name in modules() if floor(name) is None] == []


def test_no_import_circles():
    found = circles(graph())
    assert found == [], "import circles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_no_arrow_runs_up_a_floor():
    upward = sorted(f"{a} (floor {floor(a)}) -> {b} (floor {floor(b)})"
                    for a, targets in graph().items() for b in targets
                    if floor(a) is not None and floor(b) is not None and floor(b) > floor(a))
    assert upward == [], "imports from a lower floor up to a higher one:\n" + "\n".join(upward)


# Front ends on the same floor that must not import each other: each is an app on the web shell
# (web/) and what two of them share lives there or below (the issue "console/, replay/, studies/
# and the lab become apps on the web shell"). (importer, imported): packages under vlmnav_app.
APART: tuple[tuple[str, str], ...] = (
    ("studies", "console"),
)


def under(name: str, package: str) -> bool:
    return name == f"{PACKAGE}.{package}" or name.startswith(f"{PACKAGE}.{package}.")


def arrows_between(edges: dict[str, set[str]], importer: str, imported: str) -> list[str]:
    """Every arrow from a module of package `importer` to one of package `imported`."""
    return sorted(f"{a} -> {b}" for a, targets in edges.items() if under(a, importer)
                  for b in targets if under(b, imported))


def test_studies_import_nothing_of_the_console():
    found = [arrow for importer, imported in APART for arrow in arrows_between(graph(), importer, imported)]
    assert found == [], ("a front end imports another one (move what both use to web/ or below):\n"
                         + "\n".join(found))


def test_the_checks_can_fail():
    # The reader sees function-level, relative and absolute imports (and TYPE_CHECKING ones)...
    known = {"vlmnav_app.core", "vlmnav_app.core.stepper", "vlmnav_app.sim", "vlmnav_app.sim.env",
             "vlmnav_app.sim.world", "vlmnav_app.types"}
    source = ("from typing import TYPE_CHECKING\nimport numpy\nfrom . import world\n"
              "if TYPE_CHECKING:\n    from vlmnav_app.types import Goal\n"
              "def f():\n    from ..core.stepper import EpisodeStepper\n    import vlmnav_app.core\n"
              "g = lambda: __import__('vlmnav_app.sim', fromlist=['x'])\n")
    assert targets(ast.parse(source), "vlmnav_app.sim.env", False, known) == {
        "vlmnav_app.sim.world", "vlmnav_app.types", "vlmnav_app.core.stepper", "vlmnav_app.core", "vlmnav_app.sim"}
    # ...the circle finder finds a loop and only the loop...
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    # ...and that import would run up from the simulator to the core.
    assert floor("vlmnav_app.core.stepper") > floor("vlmnav_app.sim.env")
    assert floor("vlmnav_app.scenes.gallery") > floor("vlmnav_app.scenes.parts")
    assert floor("vlmnav_app.scenes.cli") == floor("vlmnav_app.cli") and floor("vlmnav_app.nothing") is None
    # ...and a study's import of the console is seen, function-level ones included.
    source = "from vlmnav_app.web.widgets import ChoiceOptions\ndef f():\n    from ..console.panels import Panels\n"
    edges = {"vlmnav_app.studies.page": targets(ast.parse(source), "vlmnav_app.studies.page", False,
                                                {"vlmnav_app.web.widgets", "vlmnav_app.console.panels"})}
    assert arrows_between(edges, "studies", "console") == ["vlmnav_app.studies.page -> vlmnav_app.console.panels"]
    assert arrows_between({"vlmnav_app.studies_x": {"vlmnav_app.console"}}, "studies", "console") == []


# Function-level imports of the package's own modules: each hides an arrow from whoever reads the
# top of the file, and one between two of our modules that would close a circle at module level
# says the code is in the wrong place. They are refused but for these (fnmatch patterns on the
# importing module and the imported one), each with its reason.
FUNCTION_LEVEL_ALLOWED: tuple[tuple[str, str, str], ...] = (
    # start-up time: `vlmnav-app --help` imports every command-line module; each registers its
    # subcommands and its handlers import what they run (viser, pybullet, the benchmarks)
    ("vlmnav_app.cli", "vlmnav_app.web.quiet", "the pybullet banner-silencer, once a command is chosen"),
    ("vlmnav_app.*.cli", "vlmnav_app.*", "a handler imports what it runs"),
    # the composition root stays light to import (resolve_scene, camera_config): the simulator
    # (pybullet), the method (cv2) and the backends (their SDKs) load when an episode is built
    ("vlmnav_app.core.build", "vlmnav_app.*", "what an episode is built from"),
    # heavy libraries, loaded when they are used
    ("vlmnav_app.vlm.registry", "vlmnav_app.vlm.*", "a backend's module (the Gemini / OpenAI SDKs) when it is made"),
    ("vlmnav_app.sim.world", "vlmnav_app.sim.render_gl", "moderngl and an EGL context, for the GL renderer only"),
    ("vlmnav_app.evaluation.calling_threads", "vlmnav_app.sim.render_gl", "the same, for a GL eval"),
    ("vlmnav_app.sim.disk_cache", "vlmnav_app.sim.occupancy", "scipy, when stored goal fields are read back"),
    ("vlmnav_app.sim.gl_indexed", "vlmnav_app.scenes.mesh_home.load", "trimesh and scipy, for a mesh home's cache key"),
    ("vlmnav_app.scenes.loader", "vlmnav_app.scenes.validation", "scipy, when a scene is validated (not at --help)"),
    ("vlmnav_app.scenes.mesh_home", "vlmnav_app.scenes.mesh_home.load", "scipy and trimesh: core/cli_args.py "
     "imports this package at --help"),
    ("vlmnav_app.scenes.mesh_home.*", "vlmnav_app.scenes.mesh_home.reader", "trimesh, when a home is read"),
    ("vlmnav_app.scenes.meshes", "vlmnav_app.scenes.mesh_home.home", "scipy, for a mesh home's colours"),
    ("vlmnav_app.scenes.gallery", "vlmnav_app.sim", "pybullet: the gallery renders through the simulator"),
    ("vlmnav_app.scenes.gallery", "vlmnav_app.scenes.reachability", "scipy, for the gallery's free-space map"),
    ("vlmnav_app.replay.exports", "vlmnav_app.replay.export_*", "a format's encoder (Pillow, PyAV, the HTML "
     "page's 3D view) when that format is exported"),
    ("vlmnav_app.replay.export_html", "vlmnav_app.replay.scene_recording", "viser's scene serialisation, for a "
     "page with the 3D view"),
    ("vlmnav_app.replay.scene_recording", "vlmnav_app.web.*", "the same: viser, inside the recording"),
    ("vlmnav_app.web.access", "vlmnav_app.web.viser_internals", "`serve` and `replay` check their token and "
     "host before viser loads"),
)


def function_level_imports(tree: ast.AST, name: str, is_package: bool, known: set[str]) -> set[str]:
    """The package's modules that module `name` imports inside a function or lambda body."""
    found = set()
    for function in ast.walk(tree):
        if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found |= targets(ast.Module(body=function.body, type_ignores=[]), name, is_package, known)
        elif isinstance(function, ast.Lambda):
            found |= targets(function.body, name, is_package, known)
    return found


def allowed_inside_a_function(importer: str, imported: str) -> bool:
    return any(fnmatch(importer, a) and fnmatch(imported, b) for a, b, _ in FUNCTION_LEVEL_ALLOWED)


def test_no_function_level_import_of_our_own_modules_but_those_allowed():
    known = set(modules())
    found = sorted(f"{name} -> {target}" for name, path in modules().items()
                   for target in function_level_imports(ast.parse(path.read_text(), str(path)), name,
                                                        path.name == "__init__.py", known)
                   if not allowed_inside_a_function(name, target))
    assert found == [], ("function-level imports of the package's own modules (move them to the top of "
                         "the file, or give the reason in FUNCTION_LEVEL_ALLOWED):\n" + "\n".join(found))


def test_the_function_level_check_can_fail():
    known = {"vlmnav_app.console.app", "vlmnav_app.console.perf", "vlmnav_app.web.images"}
    source = ("from vlmnav_app.web.images import fit_width\n"
              "def measure():\n    from .app import ConsoleApp\n    import vlmnav_app.web.images\n"
              "run = lambda: __import__('vlmnav_app.console.app')\n")
    assert function_level_imports(ast.parse(source), "vlmnav_app.console.perf", False, known) == {
        "vlmnav_app.console.app", "vlmnav_app.web.images"}
    assert function_level_imports(ast.parse("f = lambda: __import__('vlmnav_app.web.images')\n"),
                                  "vlmnav_app.console.perf", False, known) == {"vlmnav_app.web.images"}
    assert allowed_inside_a_function("vlmnav_app.replay.cli", "vlmnav_app.replay.app")
    assert not allowed_inside_a_function("vlmnav_app.console.perf", "vlmnav_app.console.app")
