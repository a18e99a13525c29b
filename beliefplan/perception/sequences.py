"""Sequences of probes of one object, as the latent models train and are evaluated on.

Algorithm 1 of the Sequential Group VAE's supplement: every epoch, each probe starts one
sequence, followed by one probe of the same object for each of the other actions, in a
random order. Objects with fewer actions give shorter sequences (padded and masked).
"""

from __future__ import annotations

import numpy as np


def object_probes(groups: np.ndarray, actions: np.ndarray) -> dict:
    """Per object id, per action, the indices of its probes.

    Parameters
    ----------
    groups : numpy.ndarray, shape (n,)
        Object id of each probe.
    actions : numpy.ndarray of str, shape (n,)

    Returns
    -------
    dict of object id to dict of action to numpy.ndarray of int
    """
    out: dict = {}
    for i, (g, a) in enumerate(zip(groups.tolist(), actions.tolist(), strict=True)):
        out.setdefault(g, {}).setdefault(a, []).append(i)
    return {g: {a: np.asarray(ix) for a, ix in d.items()} for g, d in out.items()}


def training_sequences(groups: np.ndarray, actions: np.ndarray, rng: np.random.Generator,
                       max_len: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One epoch's sequences (Algorithm 1), in a random order.

    Parameters
    ----------
    groups, actions : numpy.ndarray, shape (n,)
    rng : numpy.random.Generator
    max_len : int, optional
        Cap on the length (default: the number of distinct actions).

    Returns
    -------
    index : numpy.ndarray of int, shape (n, L)
        Probe indices, row i starting with a probe; padded with 0 where ``mask`` is false.
    mask : numpy.ndarray of bool, shape (n, L)
        True for real entries; each row's true entries come first.
    """
    table = object_probes(groups, actions)
    names = sorted(set(actions.tolist()))
    length = len(names) if max_len is None else min(max_len, len(names))
    n = len(groups)
    index = np.zeros((n, length), dtype=int)
    mask = np.zeros((n, length), dtype=bool)
    for row, i in enumerate(rng.permutation(n)):
        own = table[groups[i]]
        others = [a for a in names if a != actions[i] and a in own]
        seq = [int(i)]
        for j in rng.permutation(len(others)):
            ix = own[others[j]]
            seq.append(int(ix[rng.integers(len(ix))]))
        seq = seq[:length]
        index[row, : len(seq)] = seq
        mask[row, : len(seq)] = True
    return index, mask


def evaluation_sequences(groups: np.ndarray, actions: np.ndarray, rng: np.random.Generator,
                         per_object: int = 5, length: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Random orderings of each object's probes (one probe per action), for evaluation.

    Parameters
    ----------
    per_object : int
        Orderings drawn per object.
    length : int
        Probes per sequence; objects with fewer distinct actions give masked rows.

    Returns
    -------
    index, mask : numpy.ndarray, shape (n_objects * per_object, length)
        As :func:`training_sequences`.
    """
    table = object_probes(groups, actions)
    rows, masks = [], []
    for g in sorted(table):
        own = table[g]
        names = sorted(own)
        for _ in range(per_object):
            seq = []
            for j in rng.permutation(len(names))[:length]:
                ix = own[names[j]]
                seq.append(int(ix[rng.integers(len(ix))]))
            row = np.zeros(length, dtype=int)
            m = np.zeros(length, dtype=bool)
            row[: len(seq)], m[: len(seq)] = seq, True
            rows.append(row)
            masks.append(m)
    return np.array(rows, dtype=int).reshape(-1, length), np.array(masks).reshape(-1, length)
