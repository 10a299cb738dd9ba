"""The package dependency graph: tools -> service -> model.io_spec and tools -> model; no model <-> service cycle.

Read from the source with `ast` (every import, also the lazy ones inside functions), so that a cycle fails here
before it fails a user whose serving image has no torch.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("model", "service", "tools")
# what each package may import from the project's other packages (module prefixes)
ALLOWED = {
    "model": (),
    "service": ("model.io_spec",),
    "tools": ("model", "service"),
}


def imported_modules(path: Path) -> set[str]:
    """Every absolute module a file imports; `from model import io_spec` -> model.io_spec."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def project_imports(package: str) -> dict[str, set[str]]:
    """{file: imported modules of the other project packages} for one package (generated stubs excluded)."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        if "_proto" in path.parts:
            continue
        mods = {m for m in imported_modules(path) if m.split(".")[0] in PACKAGES and m.split(".")[0] != package}
        out[str(path.relative_to(ROOT))] = mods
    return out


def _allowed(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


@pytest.mark.parametrize("package", PACKAGES)
def test_package_imports_only_what_the_graph_allows(package):
    bad = {
        f: sorted(m for m in mods if not _allowed(m, ALLOWED[package])) for f, mods in project_imports(package).items()
    }
    bad = {f: m for f, m in bad.items() if m}
    assert not bad, f"{package} may import only {ALLOWED[package]} of the other packages: {bad}"


def test_the_checker_sees_lazy_and_from_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from model import io_spec\ndef f():\n    import service.codec\n    from tools.cli import main\n")
    assert imported_modules(src) >= {"model.io_spec", "service.codec", "tools.cli.main"}
    assert _allowed("model.io_spec", ALLOWED["service"])
    assert not _allowed("model.io_specx", ALLOWED["service"])
    assert not _allowed("model.data.scene", ALLOWED["service"])
