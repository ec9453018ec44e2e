"""No code on the 1 kHz path reads another class's private attributes (issue 30): a
class's ``_name`` is read through ``self``, ``cls``, ``super()`` or another instance
inside that same class, never from outside. The known readers are listed with their
counts, to go as the pieces they read move into the core: a new one fails this test."""

import ast
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "catchmap"
PATH_PACKAGES = ("perception", "mapping", "control", "arm", "ball")
# Other libraries' attributes that happen to start with "_" (MuJoCo's struct addresses).
FOREIGN = {"_address"}
# Readers of other classes' private state still on the path, by file: (count, why).
KNOWN = {
    "control/compiled.py": (29, "the compiled cycles read the controller's state"),
    "perception/exposure.py": (1, "the compiled exposure reads StereoVision's packed cameras"),
    "control/direct.py": (1, "the guard's wrapper calls CatchController's own cycle"),
}


def _own_names(cls: ast.ClassDef) -> set[str]:
    """The private names a class defines: its methods and the attributes it assigns on
    ``self``."""
    names = {f.name for f in cls.body if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)}
    for node in ast.walk(cls):
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            if isinstance(node.value, ast.Name) and node.value.id == "self":
                names.add(node.attr)
    return {n for n in names if n.startswith("_")}


def _foreign_reads(tree: ast.Module) -> list[str]:
    """Every ``x._name`` read of a private name from outside the class that defines it."""
    found = []

    def visit(node, own: set[str]) -> None:
        if isinstance(node, ast.ClassDef):
            own = own | _own_names(node)
        if isinstance(node, ast.Attribute):
            name, value = node.attr, node.value
            private = name.startswith("_") and not name.startswith("__")
            through_self = isinstance(value, ast.Name) and value.id in ("self", "cls")
            through_super = isinstance(value, ast.Call) and ast.unparse(value.func) == "super"
            if private and name not in FOREIGN and not (through_self or through_super):
                if name not in own:
                    found.append(ast.unparse(node))
        for child in ast.iter_child_nodes(node):
            visit(child, own)

    visit(tree, set())
    return found


def test_no_code_on_the_path_reads_another_class_s_private_attributes():
    counts = {}
    for package in PATH_PACKAGES:
        for path in sorted((SRC / package).glob("*.py")):
            reads = _foreign_reads(ast.parse(path.read_text()))
            if reads:
                counts[str(path.relative_to(SRC))] = (len(reads), reads)
    unexpected = {
        name: reads
        for name, (n, reads) in counts.items()
        if name not in KNOWN or n > KNOWN[name][0]
    }
    assert not unexpected, f"private attributes read from outside their class: {unexpected}"
    gone = [name for name in KNOWN if name not in counts or counts[name][0] < KNOWN[name][0]]
    assert not gone, f"fewer readers than listed in KNOWN (lower its count): {gone}"


def test_the_scan_finds_a_foreign_read_and_allows_its_own_class():
    code = (
        "class A:\n"
        "    def __init__(self):\n"
        "        self._x = 1\n"
        "    def twin(self, other):\n"
        "        return other._x\n"
        "def outside(a):\n"
        "    return a._x + a._y\n"
    )
    assert _foreign_reads(ast.parse(code)) == ["a._x", "a._y"]  # other._x, in A, is A's
