r"""A table of floats as CSV text, every cell as ``"%.9g" % value``, in NumPy operations.

Python formats one value in a few hundred nanoseconds; a run's
``timeseries.csv`` has a quarter of a million, so the row-by-row ``%``
dominates writing it.  :func:`format_table` writes the same bytes in array
operations on 64-bit words, a cell's text in the sixteen bytes of two words
(little-endian: its first character in the lowest byte):

- the nine significant digits :math:`D = \mathrm{round}(|x|\,10^{8-E})`,
  :math:`10^8 \le D < 10^9`, with :math:`E = \lfloor\log_{10}|x|\rfloor`
  (corrected where the logarithm is one off or the rounding carries); the
  last eight of them as the eight characters of one word, in a few
  multiplications and shifts (each digit pair, then each digit, split off
  in every lane of the word at once), and how many are significant (the
  trailing zeros ``%g`` drops);
- then the characters of ``%g``: byte 0 the sign; from byte 1 the digits,
  with a ``.`` inserted after the integer part (fixed notation,
  :math:`-4 \le E < 9`) or after the first digit (``d.dddddddde±XX``), or
  ``0.`` and :math:`-E-1` zeros before them (:math:`E < 0`); bytes 11–14 the
  exponent, byte 15 the separator.

Bytes no character was put in are zero, and the text is the words' bytes
with the zeros deleted (``bytes.translate``).  The table goes through in
chunks of about :data:`CHUNK_CELLS` cells: the temporaries stay in the cache
and are reused by the allocator, where whole-table arrays are page-faulted
in at every operation (three times slower on the 2-core machine).

The scaled value is computed with an error of a few units in its last place;
wherever that could change the rounding (its fraction within :data:`_TIE` of
one half), and for values outside :math:`[10^{-30}, 10^{30}]`, with a
three-digit exponent, or not finite but not nan, the row is written by
Python's ``%`` itself.  So the text is always ``%.9g``'s
(``tests/test_outputs.py`` checks it on edge cases and random values).
A nan is written as an empty cell.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CHUNK_CELLS", "format_table"]

#: Cells formatted in one pass of array operations (see above).
CHUNK_CELLS = 12_000
#: Fractions of the scaled value this close to 1/2 are rounded by Python (see above).
_TIE = 1e-5
#: The range formatted in array operations; beyond it Python's ``%``.
_LOW, _HIGH = 1e-30, 1e30
#: :math:`10^{8-E}` at ``E + 40``, for the exponents of the range (and one off them).
_SCALE = 10.0 ** (8 - np.arange(-40, 41))
_U = np.uint64
_64, _1, _8 = _U(64), _U(1), _U(8)
#: ``"0.000"`` as a word, the text before the digits of :math:`E = -4` (its first
#: :math:`1 - E` bytes for larger ``E``).
_ZEROS = np.frombuffer(b"0.000\0\0\0", dtype="<u8")[0]


def _digits(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nine significant digits ``D`` and exponent ``E`` of positive ``a`` (within the
    range), and where the rounding is not certain."""
    E = np.floor(np.log10(a)).astype(np.int64)
    y = a * _SCALE[E + 40]
    D = np.rint(y)
    unsure = np.abs(y - np.floor(y) - 0.5) < _TIE
    fix = (D >= 1e9).astype(np.int64) - (D < 1e8)
    if fix.any():  # the tie is that of the first scaling too: 999.9999995 carried to 1000
        E += fix
        y = a * _SCALE[E + 40]
        D = np.rint(y)
        unsure |= np.abs(y - np.floor(y) - 0.5) < _TIE
    unsure |= (D < 1e8) | (D >= 1e9)
    return D.astype(np.uint64), E, unsure


def _eight(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``r`` < 10**8 as eight ASCII digits in a word (the first in the lowest byte), and how
    many of them are significant (trailing zeros dropped).

    The two halves of four digits go to the two 32-bit lanes, then each lane's
    two pairs to its 16-bit lanes (``x // 100 == (x * 5243) >> 19`` for x <
    10**4), then each pair's digits to its bytes (``x // 10 == (x * 103) >> 10``
    for x < 100): the products stay within their lane.
    """
    hi = r // _U(10000)
    v = hi | ((r - hi * _U(10000)) << _U(32))
    hi = ((v * _U(5243)) >> _U(19)) & _U(0x0000007F0000007F)
    v = hi | ((v - hi * _U(100)) << _U(16))
    hi = ((v * _U(103)) >> _U(10)) & _U(0x000F000F000F000F)
    v = hi | ((v - hi * _U(10)) << _U(8))
    nonzero = (v | (v >> _U(2))) & _U(0x0303030303030303)  # a bit set in a digit's byte
    top = np.frexp(nonzero.astype(float))[1]  # the highest bit set, plus one; 0: none
    return v | _U(0x3030303030303030), (top + 7) // 8


def _ones(bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The low ``bits`` (0 to 128) of a (low, high) word pair set (NumPy shifts a word by
    64 or more to zero; unsigned subtraction wraps)."""
    return (_1 << bits) - _1, (_1 << (np.maximum(bits, _64) - _64)) - _1


def _words(x: np.ndarray, sep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (low, high) words of each cell's text and separator, and the cells Python
    writes (their words: the separator alone)."""
    a = np.abs(x)
    regular = (a >= _LOW) & (a <= _HIGH)
    D, E, unsure = _digits(np.where(regular, a, 1.0))
    f = D // _U(100000000)
    r8, significant = _eight(D - f * _U(100000000))
    lead = (E < 0) & (E >= -4)
    fixed = (E >= 0) & (E < 9)
    zero = a == 0.0
    python = ~(regular | zero | np.isnan(x)) | (regular & (unsure | (np.abs(E) >= 100)))
    text = regular & ~python
    # from byte 1 the digits written, ndig of them (fixed: the integer part at least)
    ndig = np.where(fixed, np.maximum(significant + 1, E + 1), significant + 1)
    lo = ((f + _U(0x30)) << _8) | (r8 << _U(16))
    hi = r8 >> _U(48)
    keep_lo, keep_hi = _ones((ndig.astype(np.uint64) + _1) << _U(3))
    lo &= keep_lo
    hi &= keep_hi
    # inserted after the first p digits: "." (if a digit follows), or "0." and zeros (lead)
    p = np.where(fixed, E + 1, np.where(lead, 0, 1))
    shift = np.where(lead, 1 - E, ndig > p).astype(np.uint64) << _U(3)
    at = (p.astype(np.uint64) + _1) << _U(3)
    left_lo, left_hi = _ones(at)
    right_lo, right_hi = lo & ~left_lo, hi & ~left_hi
    lo = (lo & left_lo) | (right_lo << shift)
    hi = (hi & left_hi) | (right_hi << shift) | (right_lo >> (_64 - shift))
    hi |= right_lo << (shift - _64)
    ins = np.where(lead, _ZEROS, _U(ord("."))) & ((_1 << shift) - _1)
    lo |= ins << at
    hi |= (ins >> (_64 - at)) | (ins << (at - _64))
    # bytes 11..14: "e±dd" (exponent notation); byte 15: the separator
    e = np.minimum(np.abs(E), 99).astype(np.uint64)
    tens = (e * _U(103)) >> _U(10)
    sign = np.where(E < 0, _U(ord("-")), _U(ord("+")))
    exponent = _U(ord("e")) | (sign << _8) | ((tens + _U(0x30)) << _U(16))
    exponent |= (e - tens * _U(10) + _U(0x30)) << _U(24)
    hi |= np.where(fixed | lead, _U(0), exponent << _U(24))
    lo = np.where(text, lo, np.where(zero, _U(ord("0") << 8), _U(0)))
    hi = np.where(text, hi, _U(0)) | (sep << _U(56))
    lo |= np.where(np.signbit(x) & (text | zero), _U(ord("-")), _U(0))
    return lo, hi, python


def _chunk(table: np.ndarray) -> bytes:
    """:func:`format_table` of a few rows."""
    rows, cols = table.shape
    x = np.ascontiguousarray(table, dtype=float).reshape(-1)
    sep = np.full(x.shape[0], ord(","), dtype=np.uint64)
    sep[cols - 1 :: cols] = ord("\n")
    words = np.empty((x.shape[0], 2), dtype="<u8")
    words[:, 0], words[:, 1], python = _words(x, sep)
    lines = words.reshape(rows, 2 * cols)
    pieces, start = [], 0
    for r in np.flatnonzero(python.reshape(rows, cols).any(axis=1)).tolist():
        pieces.append(lines[start:r].tobytes().translate(None, b"\0"))
        values = x[r * cols : (r + 1) * cols].tolist()
        pieces.append((",".join("" if v != v else f"{v:.9g}" for v in values) + "\n").encode())
        start = r + 1
    pieces.append(lines[start:].tobytes().translate(None, b"\0"))
    return b"".join(pieces)


def format_table(table: np.ndarray) -> bytes:
    """The rows of ``table`` (rows, columns), cells ``"%.9g" % value`` separated by commas,
    each row ended by a line feed; a nan as an empty cell."""
    table = np.asarray(table, dtype=float)
    rows, cols = table.shape
    if rows == 0 or cols == 0:
        return b"\n" * rows
    step = max(1, CHUNK_CELLS // cols)
    return b"".join(_chunk(table[i : i + step]) for i in range(0, rows, step))
