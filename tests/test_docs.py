"""The manual builds strictly (a broken link, anchor or missing page fails), every module has its API page,
the Markdown files' relative links resolve, the package's layers depend on each other in one direction only,
and no module imports itself through others (inside a layer too)."""

import ast
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "crane_mjx"
LAYERS = ("sim", "learn", "study", "viz", "cluster")  # each may import only the layers before it


def modules(layer: str) -> list[str]:
    return sorted(f"crane_mjx.{layer}.{p.stem}" for p in (PACKAGE / layer).glob("*.py") if p.stem != "__init__")


def test_manual_builds_strictly(tmp_path):
    proc = subprocess.run(
        ["timeout", "300", sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "site" / "api" / "sim" / "index.html").is_file()
    # the API pages are generated from the docstrings, not empty stubs
    assert "reset_side" in (tmp_path / "site" / "api" / "sim" / "index.html").read_text()


@pytest.mark.parametrize("layer", LAYERS)
def test_every_module_is_in_the_api_reference(layer):
    page = (ROOT / "docs" / "api" / f"{layer}.md").read_text()
    documented = set(re.findall(r"^::: (crane_mjx\.[\w.]+)", page, re.M))
    missing = [m for m in modules(layer) if m not in documented]
    assert not missing, f"add these modules to docs/api/{layer}.md: {missing}"


def _markdown_files() -> list[pathlib.Path]:
    tracked = subprocess.run(["git", "ls-files", "*.md"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [ROOT / name for name in tracked.stdout.split()]


def test_markdown_links_resolve_in_the_repository():
    """Every relative link of every committed Markdown file (README, docs/, experiments/, models/) names a file
    that exists where the repository browser looks for it, next to the page; the built site maps them
    (docs/hooks.py), and test_manual_builds_strictly checks that side."""
    pages = _markdown_files()
    assert ROOT / "README.md" in pages and ROOT / "docs" / "index.md" in pages
    broken = []
    for page in pages:
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code blocks hold commands, not links
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" not in target and not target.startswith("mailto:") and not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, broken


def _imported_layers(path: pathlib.Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if len(parts) >= 2 and parts[0] == "crane_mjx" and parts[1] in LAYERS:
                found.add(parts[1])
    return found


def test_layers_depend_in_one_direction():
    """sim knows nothing of learning or studies; learn knows nothing of studies; only viz draws."""
    wrong = []
    for k, layer in enumerate(LAYERS):
        allowed = set(LAYERS[: k + 1])
        for path in sorted((PACKAGE / layer).glob("*.py")):
            extra = _imported_layers(path) - allowed
            if extra:
                wrong.append(f"{path.relative_to(ROOT)} imports {sorted(extra)}")
    assert not wrong, wrong


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports, at the top or inside a function (a function-local import
    hides a circle from Python at import time, not from the design)."""
    names = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in names.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                candidates = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
            elif isinstance(node, ast.Import):
                candidates = [a.name for a in node.names]
            else:
                continue
            # 'from crane_mjx.study import plan' names the module crane_mjx.study.plan
            deps.update(c for c in candidates if c in names and c not in (name, "crane_mjx"))
        graph[name] = deps
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_module_imports_itself_through_others():
    graph = import_graph()
    assert len(graph) > 50 and "crane_mjx.study.plan" in graph["crane_mjx.study.figures"]
    assert import_cycles(graph) == []
    # the check itself finds a circle
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
