"""How a result kind is declared: its arrays, each with a name, shape letters, a unit and a dtype.

A shape is written as text, ``"n,3"``: a letter (or a word) is a dimension bound at its first use
in a file (every array of ``n`` rows has the same ``n``), a number is fixed, ``""`` is a scalar. The
dtype is ``"f8"`` (float64), ``"i8"`` (int64), ``"b1"`` (bool) or ``"U"`` (text, any length).

From one :class:`Kind` come the writer's check (:func:`robosculpt.schema.checks.check_written`),
the reader's validation (:func:`robosculpt.schema.checks.validate`) and the array tables of
``docs/FORMATS.md`` (:meth:`Kind.table`, through ``scripts/gen_formats.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

from ..errors import InvalidInput

__all__ = ["Array", "Kind", "Dim", "DTYPES"]

#: A dimension of a declared shape: a letter bound per file, or a fixed size.
Dim = str | int
#: The declared dtypes: the numpy dtype a writer must write, and the kinds a reader accepts.
DTYPES: dict[str, tuple[str, str, str]] = {
    # declared: (numpy dtype written, dtype kinds read, what a reader expects, in words)
    "f8": ("float64", "iuf", "numbers"),
    "i8": ("int64", "iu", "integers"),
    "b1": ("bool", "biu", "booleans"),
    "U": ("<U", "U", "text"),
}


@dataclass(frozen=True)
class Array:
    """One array of a result kind.

    Attributes:
        name: The array's name in the file; with ``{}`` a family (``min_distance_{}``: one array a group).
        shape: Shape letters, ``"n,3"`` (see the module docstring).
        unit: SI unit (``"m"``, ``"rad"``, ``"s"``, ``"1"`` for a pure number, ``""`` for text and flags).
        dtype: ``"f8"``, ``"i8"``, ``"b1"`` or ``"U"``.
        doc: What it holds (the thesis's symbol and equation where there is one).
        infinite: It may hold +-inf (never NaN).
    """

    name: str
    shape: str
    unit: str
    dtype: str
    doc: str
    infinite: bool = False

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ValueError(f"{self.name}: unknown dtype {self.dtype!r}")

    @property
    def dims(self) -> tuple[Dim, ...]:
        """The shape as a tuple: ``"n,3"`` -> ``("n", 3)``."""
        return tuple(int(d) if d.isdigit() else d for d in self.shape.split(",") if d)

    @property
    def family(self) -> bool:
        """Whether the name is a pattern (``min_distance_{}``) rather than one array."""
        return "{}" in self.name

    def matches(self, name: str) -> bool:
        """Whether ``name`` is this array (or one of this family)."""
        if not self.family:
            return name == self.name
        head, _, tail = self.name.partition("{}")
        return name.startswith(head) and name.endswith(tail) and len(name) > len(head) + len(tail)

    def renamed(self, letters: Mapping[str, str]) -> Array:
        """The same array with its shape letters renamed (a task's ``n`` rows are a run's ``m``)."""
        return replace(self, shape=",".join(letters.get(d, d) for d in self.shape.split(",")) if self.shape else "")


@dataclass(frozen=True)
class Kind:
    """One kind of result file, declared once.

    Attributes:
        name: The value of ``result_kind``.
        written_by: The commands that write it (for FORMATS).
        arrays: The kind's own arrays.
        required: The names it must hold (files without ``result_kind`` are recognised by them).
        borrowed: Arrays of another kind that a file of this one holds too (the task's, in a run): where the file
            holds ``prefix + name``, that one is the borrowed array and ``name`` the kind's own (``alpha``: the
            constrained run's path-speed scaling, ``task_alpha`` the task's self-rotation).
        prefix: See ``borrowed``.
        samples: The letter whose size 0 means the file holds no samples.
    """

    name: str
    written_by: str
    arrays: tuple[Array, ...]
    required: tuple[str, ...]
    borrowed: tuple[Array, ...] = ()
    prefix: str = ""
    samples: str = "n"

    def __post_init__(self) -> None:
        names = [a.name for a in self.arrays + self.borrowed]
        missing = [r for r in self.required if r not in names]
        if missing:
            raise ValueError(f"{self.name}: required arrays not declared: {missing}")

    @property
    def kind(self) -> str:
        """The kind's name (as ``result_kind`` holds it)."""
        return self.name

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the declared arrays (families with ``{}``), in declaration order."""
        return tuple(dict.fromkeys(a.name for a in self.arrays + self.borrowed))

    def declared(self, present: Iterable[str]) -> dict[str, Array]:
        """The declaration of each of ``present``'s names this kind declares (an undeclared name is left out)."""
        present = list(present)
        here = set(present)
        own = {a.name: a for a in self.arrays if not a.family}
        theirs = {a.name: a for a in self.borrowed}
        out: dict[str, Array] = {}
        for name in present:
            stem = name[len(self.prefix) :] if self.prefix and name.startswith(self.prefix) else ""
            if stem in theirs:
                out[name] = theirs[stem]  # task_alpha: the task's alpha
            elif name in theirs and self.prefix + name not in here:
                out[name] = theirs[name]
            elif name in own:
                out[name] = own[name]
            else:
                family = next((a for a in self.arrays if a.family and a.matches(name)), None)
                if family is not None:
                    out[name] = family
        return out

    def matches(self, data: Mapping[str, object]) -> bool:
        """True when ``data`` says it is of this kind, or (older files) holds every required array."""
        from .names import KIND

        if KIND in data:
            return str(data[KIND]) == self.name
        return all(k in data for k in self.required)

    def check(self, data: Mapping[str, object], source: str = "file") -> None:
        """Raise :class:`InvalidInput` naming the missing arrays, if any."""
        missing = [k for k in self.required if k not in data]
        if missing:
            raise InvalidInput(
                f"not a {self.name} file: it lacks arrays", field=source, value=missing, expected=", ".join(self.required)
            )

    def table(self, leave_out: Iterable[str] = ()) -> str:
        """The kind's own arrays (but ``leave_out``'s) as a Markdown table (``docs/FORMATS.md``)."""
        rows = ["| array | shape | unit | dtype | meaning |", "|---|---|---|---|---|"]
        skip = set(leave_out)
        for a in (a for a in self.arrays if a.name not in skip):  # the borrowed ones are in their own kind's table
            name = f"`{a.name.replace('{}', '*')}`"
            shape = f"({a.shape})" if a.shape else "scalar"
            need = " (required)" if a.name in self.required else ""
            doc = a.doc + ("; may be inf" if a.infinite else "") + need
            rows.append(f"| {name} | {shape} | {a.unit or '-'} | {a.dtype} | {doc.replace('|', chr(92) + '|')} |")
        return "\n".join(rows)
