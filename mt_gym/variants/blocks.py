"""Random numbers kept in blocks per slot (sub-env): the shared core of the vector env's reset
draws (:class:`mt_gym.envs.vector.BlockDraws`) and the sensor noise
(:class:`mt_gym.variants.sensing.NormalDraws`).

Each slot's numbers come from its own generator, a block of many at a time (one generator call
per block rather than per reset or step), so a slot's stream does not depend on how many
other slots draw alongside it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["next_in_blocks", "refill_spent"]


def next_in_blocks(buffer: NDArray[np.float64], used: NDArray[np.int64],
                   index: NDArray[np.intp] | None, refill: Callable[[int], None],
                   starts: NDArray[np.intp] | None = None) -> NDArray[np.float64]:
    """The next item of each slot in ``index`` (``None``: every slot, in order) from the
    blocks ``buffer`` (slots, block, ...) of which ``used`` items per slot are spent. A slot
    whose block is spent gets ``refill(slot)`` (which rewrites ``buffer[slot]``) and its count
    reset to 0, in the order of ``index``; the counts are not advanced. ``starts``, for
    ``index`` ``None``, is each slot's first row in the flattened buffer,
    ``arange(slots) * block``, kept by the caller so that a draw for every slot need not
    build it."""
    block = buffer.shape[1]
    counts = used if index is None else used[index]
    spent = np.flatnonzero(counts >= block)
    if spent.size:
        _refill(used, spent if index is None else index[spent], refill)
        counts[spent] = 0  # the copy of their counts (index None: used itself, zeroed already)
    if index is not None:
        first = index * block
    else:
        first = np.arange(buffer.shape[0]) * block if starts is None else starts
    # one flat gather (np.take is several times faster than fancy indexing on 2 axes)
    return np.take(buffer.reshape((-1,) + buffer.shape[2:]), first + counts, axis=0)


def refill_spent(buffer: NDArray[np.float64], used: NDArray[np.int64], index: NDArray[np.intp],
                 refill: Callable[[int], None]) -> None:
    """Refill the spent blocks of the slots in ``index``, in its order, as
    :func:`next_in_blocks` does before it takes their next items (the compiled vector env takes
    them itself, and asks for this where a restart's block is spent)."""
    spent = index[used[index] >= buffer.shape[1]]
    if spent.size:
        _refill(used, spent, refill)


def _refill(used: NDArray[np.int64], slots: NDArray[np.intp], refill: Callable[[int], None],
            ) -> None:
    for i in slots.tolist():
        refill(i)
    used[slots] = 0
