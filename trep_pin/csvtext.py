r"""A table of floats as CSV text, every cell as ``"%.9g" % value``, in NumPy operations.

Python formats one value in a few hundred nanoseconds; a run's
``timeseries.csv`` has a quarter of a million, so the row-by-row ``%``
dominates writing it.  :func:`format_table` writes the same bytes in array
operations: for each finite value :math:`x \ne 0` the nine significant
digits :math:`D = \mathrm{round}(|x|\,10^{8-E})`, :math:`10^8 \le D < 10^9`,
with :math:`E = \lfloor\log_{10}|x|\rfloor` (corrected where the logarithm
is one off or the rounding carries), then the characters of ``%g``: fixed
notation for :math:`-4 \le E < 9`, else ``d.dddddddde±XX``, trailing zeros
dropped.

The scaled value is computed in floating point with an error of at most two
units in its last place; wherever that could change the rounding (its
fraction within :data:`_TIE` of one half), and for values outside
:math:`[10^{-30}, 10^{30}]` or not finite but not nan, the cell is written
by Python's ``%`` itself.  So the text is always ``%.9g``'s
(``tests/test_outputs.py`` checks it on edge cases and random values).
A nan is written as an empty cell.
"""

from __future__ import annotations

import numpy as np

__all__ = ["format_table"]

#: Fractions of the scaled value this close to 1/2 are rounded by Python (see above).
_TIE = 1e-5
#: The range formatted in array operations; beyond it Python's ``%`` [-].
_LOW, _HIGH = 1e-30, 1e30
#: ``10**k`` for k in [0, 22], every one exact.
_POW10 = 10.0 ** np.arange(23)
#: Character slots of a cell: sign, "0.000" (E < 0), nine digits and the dot, "e±ddd", the
#: separator.
_SLOTS = 1 + 5 + 10 + 5 + 1


def _scaled(a: np.ndarray, E: np.ndarray) -> np.ndarray:
    r""":math:`a\,10^{8-E}` with at most two roundings: exact powers of ten, one multiply
    or divide where :math:`|8-E| \le 22`, a second multiply for tiny values."""
    k = 8 - E
    k1 = np.clip(k, -22, 22)
    p1 = _POW10[np.abs(k1)]
    y = np.where(k1 >= 0, a * p1, a / p1)
    if (k > 22).any():
        y = np.where(k > 22, y * _POW10[np.clip(k - 22, 0, 22)], y)
    return y


def _digits(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nine significant digits ``D`` and exponent ``E`` of positive ``a``, and where the
    rounding is not certain."""
    E = np.floor(np.log10(a)).astype(np.int64)
    y = _scaled(a, E)
    fix = np.where(np.rint(y) >= 1e9, 1, np.where(np.rint(y) < 1e8, -1, 0))
    if fix.any():
        E = E + fix
        y = _scaled(a, E)
    D = np.rint(y)
    unsure = (np.abs(y - np.floor(y) - 0.5) < _TIE) | (D < 1e8) | (D >= 1e9)
    return D.astype(np.int32), E.astype(np.int32), unsure


def _cells(D, E, negative, zero, sep) -> tuple[np.ndarray, np.ndarray]:
    """The character grid (:data:`_SLOTS`, cells) and which slots are kept."""
    n = D.shape[0]
    grid = np.empty((_SLOTS, n), dtype=np.uint8)
    keep = np.empty((_SLOTS, n), dtype=bool)
    body = ~zero
    fixed = (E >= -4) & (E < 9)
    lead = fixed & (E < 0)  # "0." and -E - 1 zeros
    grid[0] = ord("-")
    keep[0] = negative
    grid[1:6] = np.frombuffer(b"0.000", dtype=np.uint8)[:, None]
    keep[1] = lead | zero
    keep[2] = lead
    for j in range(3):
        keep[3 + j] = lead & (-E - 1 > j)
    digs = D[None, :] // (10 ** np.arange(8, -1, -1, dtype=np.int32))[:, None]
    digs %= 10
    written = np.full(n, 9, dtype=np.int32)  # digits written: D without its trailing zeros
    for j in range(8, 0, -1):
        written -= (digs[j] == 0) & (written == j + 1)
    point = np.where(fixed & (E >= 0), E + 1, np.where(fixed, 0, 1))  # digits before the dot
    written = np.maximum(written, np.where(fixed & (E >= 0), E + 1, 1))
    chars = (digs + ord("0")).astype(np.uint8)
    dot = np.where((point > 0) & (point < written), point, 9)  # its slot among the ten; 9: none
    for j in range(10):  # slot j: digit j before the dot, the dot, digit j - 1 after it
        before, after = chars[min(j, 8)], chars[j - 1] if j else chars[0]
        grid[6 + j] = np.where(j < dot, before, np.where(j == dot, ord("."), after))
        kept = np.where(j < dot, j < written, np.where(j == dot, True, j - 1 < written))
        keep[6 + j] = body & kept
        if j == 9:
            keep[6 + j] &= dot < 9
    e = np.abs(E)
    expo = ~fixed & body
    grid[16] = ord("e")
    grid[17] = np.where(E < 0, ord("-"), ord("+"))
    grid[18] = e // 100 + ord("0")
    grid[19] = (e // 10) % 10 + ord("0")
    grid[20] = e % 10 + ord("0")
    keep[16] = keep[17] = keep[19] = keep[20] = expo
    keep[18] = expo & (e >= 100)
    grid[21] = sep
    keep[21] = True
    return grid, keep


def format_table(table: np.ndarray) -> bytes:
    """The rows of ``table`` (rows, columns), cells ``"%.9g" % value`` separated by commas,
    each row ended by a line feed; a nan as an empty cell."""
    rows, cols = table.shape
    x = np.ascontiguousarray(table, dtype=float).reshape(-1)
    nan = np.isnan(x)
    a = np.abs(x)
    zero = a == 0.0
    regular = ~nan & (a >= _LOW) & (a <= _HIGH)
    python = ~nan & ~regular & ~zero
    safe = np.where(regular, a, 1.0)
    D, E, unsure = _digits(safe)
    python |= regular & unsure
    D = np.where(regular, D, 100000000)
    E = np.where(regular, E, 0)
    sep = np.full(x.shape[0], ord(","), dtype=np.uint8)
    sep[cols - 1 :: cols] = ord("\n")
    grid, keep = _cells(D, E, np.signbit(x) & ~nan, zero, sep)
    keep[:-1, nan | python] = False
    grid, keep = np.ascontiguousarray(grid.T), np.ascontiguousarray(keep.T)
    if not python.any():
        return grid[keep].tobytes()
    return _patched(grid, keep, x, python, rows, cols)


def _patched(grid, keep, x, python, rows, cols) -> bytes:
    """The text with the cells of ``python`` written by Python's ``%``: the rows that hold
    one are formatted whole, the others kept from the grid."""
    lengths = np.count_nonzero(keep.reshape(rows, cols * _SLOTS), axis=1)
    ends = np.cumsum(lengths)
    text = grid[keep].tobytes()
    pieces, start = [], 0
    for r in np.flatnonzero(python.reshape(rows, cols).any(axis=1)).tolist():
        begin = int(ends[r] - lengths[r])
        values = x[r * cols : (r + 1) * cols].tolist()
        line = ",".join("" if v != v else f"{v:.9g}" for v in values) + "\n"
        pieces += [text[start:begin], line.encode()]
        start = int(ends[r])
    pieces.append(text[start:])
    return b"".join(pieces)
