"""Floating-point flags for the compiled (numba) kernels.

``REORDER_SUMS`` lets LLVM reassociate and fuse the additions of a sum (the ``reassoc`` and
``contract`` fast-math flags), so that a dot product runs as several independent partial sums
in vector registers instead of one chain of dependent additions: for the matrix-vector
products of a few dozen unknowns in the STM iteration that chain, four cycles per term, was
most of their time (BENCHMARKS.md). Results change only in the last bits (rounding of a
different summation order). The other fast-math flags are left off on purpose: no kernel may
assume that NaN or infinity cannot occur, so the checks that catch them still work.
"""

REORDER_SUMS = {"reassoc", "contract"}
