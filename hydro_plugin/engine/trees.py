"""Which dofs move each fluid sphere, and how MuJoCo's kinematic trees group them (init time).

The sphere-space solve (:mod:`hydro_plugin.engine.sphere_space`) uses two structures that the
model fixes once:

- each sphere's centre moves only with the dofs of its body's chain (its own and its ancestors'
  dofs, ``dof_parentid``), so a row of the centre Jacobian J has that many nonzeros, and J q',
  J^T g cost the chain's length instead of nv;
- MuJoCo's M is block diagonal over kinematic trees (``tree_dofadr``, ``tree_dofnum``), and so is
  the integrator's matrix W when no tendon or multi-joint actuator couples two trees (checked on
  the sparsity of M and of D = d(qfrc_smooth)/dq'): then S = J W^-1 J^T is block diagonal too,
  one block per tree that holds fluid spheres, and each W block is a small dense matrix.

:func:`plan` returns both as integer tables for the instance buffer (:mod:`.instance`); a model
whose M couples trees gets no plan and is solved densely.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Words per fluid tree in the tree table: first dof, dof count, first entry of the tree's
#: spheres in the sphere list, their count, first joint, joint count, and the offsets of its
#: blocks in the W, pivot, X (W^-1 J^T), S and preconditioner-pivot sections (the
#: preconditioner's blocks have S's shapes and lie at the S offsets of their own section).
TREE_WORDS = 11
#: The float64 sections of the per-tree blocks (sizes in TreePlan.sizes).
BLOCK_SECTIONS = ("wblk", "wpiv", "xblk", "sblk", "pblk", "ppiv")
(T_DOF, T_NDOF, T_SPH, T_NSPH, T_JNT, T_NJNT, T_W, T_WPIV, T_X, T_S, T_PPIV) = range(11)


@dataclass
class TreePlan:
    """The tables of the module docstring, as the instance buffer stores them."""

    implicit: bool  # W stays block diagonal for the implicit integrators (D within trees)
    chain: np.ndarray  # int64: n + 1 offsets into the dof list, then the dofs (ascending)
    table: np.ndarray  # int64: fluid-tree count, TREE_WORDS per tree, then the sphere list
    sizes: dict = field(default_factory=dict)  # float64 words of the per-tree block sections


def _chain(view, body: int) -> list[int]:
    """The dofs that move `body` (its own and its ancestors'), ascending."""
    m = view.m
    parent = view.array("body_parentid", m.nbody)
    dofadr = view.array("body_dofadr", m.nbody)
    dofnum = view.array("body_dofnum", m.nbody)
    dof_parent = view.array("dof_parentid", m.nv)
    b = body
    while b > 0 and dofnum[b] == 0:
        b = int(parent[b])
    if b <= 0:
        return []
    dofs = []
    a = int(dofadr[b] + dofnum[b] - 1)
    while a >= 0:
        dofs.append(a)
        a = int(dof_parent[a])
    return sorted(dofs)


def _within_trees(view, prefix: str, dof_tree: np.ndarray) -> bool:
    """Whether the sparse matrix `prefix` (M or D: rows of dofs) couples no two trees."""
    m = view.m
    rownnz = view.array(f"{prefix}_rownnz", m.nv)
    rowadr = view.array(f"{prefix}_rowadr", m.nv)
    nnz = int(rowadr[-1] + rownnz[-1]) if m.nv else 0
    colind = view.array(f"{prefix}_colind", nnz)
    rows = np.repeat(np.arange(m.nv), rownnz)
    return bool(np.all(dof_tree[rows] == dof_tree[colind[:nnz]]))


def plan(view, bodies: list[int]) -> TreePlan | None:
    """The chains of the fluid spheres on `bodies` and their trees, or None when M couples
    kinematic trees (then only the dense solve applies)."""
    m = view.m
    dof_tree = view.array("dof_treeid", m.nv)
    if not _within_trees(view, "M", dof_tree):
        return None
    chains = [_chain(view, b) for b in bodies]
    offsets = np.cumsum([0] + [len(c) for c in chains])
    chain = np.concatenate([offsets, *[np.asarray(c, dtype=np.int64) for c in chains]])
    tree_dofadr = view.array("tree_dofadr", m.ntree)
    tree_dofnum = view.array("tree_dofnum", m.ntree)
    jnt_dofadr = view.array("jnt_dofadr", m.njnt)
    trees: dict[int, list[int]] = {}
    for s, c in enumerate(chains):
        if c:  # a sphere fixed to the world moves with no dof: it is in no tree
            trees.setdefault(int(dof_tree[c[0]]), []).append(s)
    table = [len(trees)]
    spheres: list[int] = []
    sizes = dict.fromkeys(BLOCK_SECTIONS, 0)
    for t, members in sorted(trees.items()):
        a0, k = int(tree_dofadr[t]), int(tree_dofnum[t])
        joints = np.flatnonzero((jnt_dofadr >= a0) & (jnt_dofadr < a0 + k))
        m3 = 3 * len(members)
        table += [a0, k, len(spheres), len(members), int(joints[0]), len(joints)]
        table += [sizes["wblk"], sizes["wpiv"], sizes["xblk"], sizes["sblk"], sizes["ppiv"]]
        sizes["wblk"] += k * k
        sizes["wpiv"] += k
        sizes["xblk"] += k * m3
        sizes["sblk"] += m3 * m3
        sizes["ppiv"] += m3
        spheres += members
    sizes["pblk"] = sizes["sblk"]
    implicit = m.nD == 0 or _within_trees(view, "D", dof_tree)
    return TreePlan(
        implicit=implicit,
        chain=chain.astype(np.int64),
        table=np.asarray(table + spheres, dtype=np.int64),
        sizes=sizes,
    )
