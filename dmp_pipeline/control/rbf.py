"""Gaussian RBF networks (eqs. 27-29) and the adaptive estimates of M, C, G and r (eqs. 39-41, 48).

Basis functions
---------------
Eq. (28), ``s_i(x) = exp(-|x - kappa_i|^2 / chi_i^2)``, is applied to *normalised* inputs: each
input dimension ``d`` is divided by its own width ``chi_d = width * spacing_d``, where
``spacing_d`` is the distance between neighbouring node centres of that dimension. So, in
physical units,

    s_i(x) = exp(-sum_d ((x_d - kappa_id) / chi_d)^2)                                   (28)

(inputs of different units and ranges, rad and rad/s, get comparable resolution).

Node placement (the paper's section V-A: "three nodes for each input dimension, centres
distributed evenly within the limits of the joint position and joint velocity"):

* :class:`GridSpec` is one 7-D (in general m-D) block: ``nodes`` centres per dimension at
  ``lower + j * spacing``, ``j = 0..nodes-1``, from the lower to the upper limit
  (``spacing = (upper - lower) / (nodes - 1)``), and the full tensor grid of
  ``nodes^m`` centres: ``N = 3^7 = 2187`` for one arm's joint angles.
* The networks' inputs are concatenations of such blocks: ``theta`` (joint limits),
  ``theta_dot`` and ``v_d`` (+-velocity limits) and ``v_d_dot`` (+-acceleration range).
  A full grid over 14 or 28 dimensions (3^14, 3^28 nodes) is impossible, and the paper
  gives ``2N`` nodes for C-hat(theta, theta_dot) and ``4N`` for r-hat(theta, theta_dot, v_d,
  v_d_dot): ``N`` per 7-D input block. :class:`CrossGridRBF` places them so: for every block
  ``b`` one sub-grid, the ``N``-node grid over block ``b``'s coordinates with the *other*
  blocks' coordinates at the centre of their ranges (a "cross" of the tensor grid through
  its centre). Each node is an ordinary eq. (28) Gaussian of the whole input.

Widths: ``width = 1`` (the default) makes ``chi_d`` the node spacing, so neighbouring nodes
of a dimension overlap at ``exp(-1)`` and the far node of a 3-node axis still sees
``exp(-4)``; for Baxter's s1 (limits -2.147..1.047 rad) the theta centres are -2.147, -0.55
and 1.047 rad with ``chi = 1.597`` rad. Everything is then smooth over the small region the
circle visits (``|S_G|^2 = 4.6-4.9`` along it).

Separable evaluation (the fast path)
------------------------------------
A Gaussian with a diagonal width is a product of one-dimensional factors, so the
activations of a tensor grid are an outer product (:func:`grid_activations`) instead of
2187 distances in 7-D. :class:`FastDynamicsNetworks` splits the 7 dimensions of a block into
groups of 3 and 4: from the 7 x 3 factors ``exp(-((x_d - c_dj) / chi_d)^2)`` it forms both
groups' tables (their outer products: 27 and 81 values) and the block's centre activation
``exp(-|z|^2)``; the 2187 activations are the 27 x 81 outer product of the tables. A cross
sub-grid's activations are the block's grid activations times the other blocks' centre
activations (scalars).

Networks and update law
-----------------------
With ``n`` joints and the basis ``S`` of a network (length ``N_net``):

* vector estimates (eq. 41): ``G-hat = W_G^T S_G(theta)``, ``r-hat = W_r^T S_r(...)`` with
  weights of shape ``(N_net, n)`` (``N`` and ``4N`` nodes);
* matrix estimates: ``M-hat(theta) = W_M^T S_M`` with the paper's block form
  ``W_M in R^{nN x n}``, ``S_M = blockdiag(S, ..., S) in R^{nN x n}``, so that
  ``M-hat v = W_M^T (v kron S)``. We store ``W_M`` as ``(N, n, n)`` with
  ``W[k, j, i] = W_M^paper[j N + k, i]``; the same for C-hat (``2N`` nodes).
* update law (eq. 48), integrated with explicit Euler at the control step ``dt``:
  ``W <- W - dt Gamma ((S kron u) e_v^T + rho W)`` with ``u = v_d_dot`` for M, ``v_d`` for C
  and ``u = 1`` for G and r. The torque of a step uses the weights *before* its update.

For Baxter (n = 7, N = 2187) that is 107,163 (M) + 214,326 (C) + 15,309 (G) + 61,236 (r)
= 398,034 weights.

:class:`PlainDynamicsNetworks` is a direct transcription (full centre list, dense Euler update
of every weight each step), :class:`FastDynamicsNetworks` the same arithmetic organised for
speed (tested equal to 1e-11 in float64, through flushes and renormalisations):

* separable activations, computed once per block and shared by the four networks;
* the weights of each activation block stored side by side, so one matrix-vector product
  per block (four per step) gives all four estimates, and a small readout combines them;
  every block is stored transposed, ``(w, N)`` (one row of ``N`` weights per weight column),
  so the product is ``w`` long dot products and the flush runs along the rows;
* the ``rho`` decay of eq. (48) kept as one scalar factor per network (``W = alpha V``,
  renormalised at a flush when ``alpha < 1e-6``);
* the rank-1 updates of the last ``flush_every`` steps kept pending: their effect on a new
  output is a sum over the pending steps of kernel values ``phi_tau . phi_t``, and for a
  tensor grid ``P_tau . P_t`` is the product of the two groups' table dot products (27 and
  81 terms); every ``flush_every`` steps they are added to the weights in one matrix
  product per block.

Organisation
------------
A step is one compiled call (:mod:`._kernels`, numba; results are bit-identical run to run):
the observation checks and the control law, the activations, the four mat-vec products, the
readout with the pending kernel sums, the torque and the update bookkeeping; a flush is a
second one. Small numpy calls would dominate a step otherwise. The products are compiled
loops, not BLAS, so neither their speed nor their result depends on a BLAS thread pool
(OpenBLAS's default two threads made the flush 5-25x slower on a busy 2-core machine; see
:mod:`._kernels`). The four mat-vec products
read every weight once per step: they are the floor of any implementation. A rank-1 update
of all weights in place each step (BLAS ``ger``) costs more than the pending scheme (the
flush plus the kernel sums); ``flush_every = 32`` sits in the flat middle of the measured
range. Weights may be stored in float32 (the default; torques stay within 5e-7 relative of
the float64 reference). The measured times of each part are in ``benchmarks/README.md``
(``bench_control.py``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..validation import check_choice, check_int, check_number, check_positive, check_vector
from . import _kernels

#: Networks in the order of the rows returned by ``estimate``: M-hat v_d_dot, C-hat v_d, G-hat, r-hat.
NETWORKS = ("M", "C", "G", "r")
#: Input blocks: joint angles, joint velocities, desired velocity v_d, its derivative v_d_dot.
BLOCKS = ("theta", "theta_dot", "v_d", "v_d_dot")
#: Blocks each network reads (eq. 39): M(theta), C(theta, theta_dot), G(theta), r(theta, theta_dot, v_d, v_d_dot).
NETWORK_BLOCKS = {"M": (0,), "C": (0, 1), "G": (0,), "r": (0, 1, 2, 3)}
#: Matrix estimates (M, C) multiply a vector (v_d_dot, v_d); vector estimates (G, r) do not.
MATRIX_NETWORKS = {"M": True, "C": True, "G": False, "r": False}


# ----------------------------------------------------------------------------------------------
# Basis functions
# ----------------------------------------------------------------------------------------------

def gaussian_rbf(x: np.ndarray, centres: np.ndarray, chi: np.ndarray | float) -> np.ndarray:
    """Eq. (28) for every node (plain path): ``exp(-sum_d ((x_d - kappa_id) / chi_d)^2)``.

    Parameters
    ----------
    x : array of shape (m,)
        Input.
    centres : array of shape (N, m)
        Node centres ``kappa_i``.
    chi : float or array of shape (m,)
        Width per input dimension (same unit as ``x``).

    Returns
    -------
    ndarray of shape (N,)
    """
    diff = (np.asarray(x, dtype=float)[None, :] - centres) / chi
    return np.exp(-np.sum(diff * diff, axis=1))


def grid_activations(factors: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Activations of a tensor grid from its per-dimension factors (separable eq. 28).

    Parameters
    ----------
    factors : array of shape (..., m, nodes)
        ``factors[..., d, j] = exp(-((x_d - c_dj) / chi_d)^2)``.
    out : array of shape (..., nodes**m), optional
        Written in place (it may have another float dtype).

    Returns
    -------
    ndarray of shape (..., nodes**m)
        Outer product over the ``m`` dimensions, the first dimension varying slowest (the
        order of :meth:`GridSpec.centres`).
    """
    factors = np.asarray(factors)
    batch, (m, nodes) = factors.shape[:-2], factors.shape[-2:]
    if m == 1:
        if out is None:
            return factors[..., 0, :].copy()
        out[...] = factors[..., 0, :]
        return out
    # build from the last dimension up, so that every product has a long inner loop
    acc = factors[..., m - 1, :]
    for d in range(m - 2, 0, -1):
        acc = (factors[..., d, :, None] * acc[..., None, :]).reshape(*batch, -1)
    first = factors[..., 0, :, None]
    if out is None:
        return (first * acc[..., None, :]).reshape(*batch, -1)
    view = out.reshape(*batch, nodes, -1)
    if not np.shares_memory(view, out):  # pragma: no cover - reshape of a contiguous row is a view
        raise InvalidInputError("grid_activations: out must allow a reshaping view")
    np.multiply(first, acc[..., None, :], out=view)
    return out


def _vector(name: str, value: object, size: int | None = None) -> np.ndarray:
    """:func:`~dmp_pipeline.validation.check_vector`, read-only (a grid's bounds never change)."""
    array = check_vector(name, value, size)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class GridSpec:
    """A tensor grid of Gaussian nodes over one input block.

    Parameters
    ----------
    lower, upper : array of shape (m,)
        Range of each input dimension (the outermost centres); ``upper > lower``.
    nodes : int, default 3
        Centres per dimension (>= 2), evenly spread from ``lower`` to ``upper``.
    width : float, default 1.0
        Gaussian width ``chi`` in units of the centre spacing of each dimension.
    """

    lower: np.ndarray
    upper: np.ndarray
    nodes: int = 3
    width: float = 1.0

    def __post_init__(self) -> None:
        lower = _vector("grid lower", self.lower)
        upper = _vector("grid upper", self.upper, lower.size)
        if np.any(upper <= lower):
            raise InvalidInputError(f"grid upper must exceed lower in every dimension, got "
                                    f"lower={lower.tolist()}, upper={upper.tolist()}")
        nodes = check_int("grid nodes", self.nodes, minimum=2)
        check_positive("grid width", self.width)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "nodes", nodes)

    @property
    def n_dims(self) -> int:
        """Input dimension ``m``."""
        return int(self.lower.size)

    @property
    def n_nodes(self) -> int:
        """``nodes ** m``."""
        return self.nodes ** self.n_dims

    @property
    def spacing(self) -> np.ndarray:
        """Distance between neighbouring centres per dimension, shape (m,)."""
        return (self.upper - self.lower) / (self.nodes - 1)

    @property
    def chi(self) -> np.ndarray:
        """Gaussian width per dimension (input units), shape (m,)."""
        return self.width * self.spacing

    @property
    def midpoint(self) -> np.ndarray:
        """Centre of the range per dimension, shape (m,)."""
        return 0.5 * (self.lower + self.upper)

    def axis_centres(self) -> np.ndarray:
        """Centres per dimension, shape (m, nodes)."""
        return self.lower[:, None] + np.arange(self.nodes)[None, :] * self.spacing[:, None]

    def unit_centres(self) -> np.ndarray:
        """Centres per dimension relative to the midpoint in units of ``chi``, shape (nodes,)."""
        return (np.arange(self.nodes) - 0.5 * (self.nodes - 1)) / self.width

    def centres(self) -> np.ndarray:
        """All ``nodes^m`` centres, shape (nodes^m, m), first dimension varying slowest."""
        axes = self.axis_centres()
        return np.array(list(itertools.product(*axes)), dtype=float).reshape(self.n_nodes, self.n_dims)

    def factors(self, x: np.ndarray) -> np.ndarray:
        """Per-dimension Gaussian factors, shape (m, nodes)."""
        z = (np.asarray(x, dtype=float) - self.midpoint) / self.chi
        d = z[:, None] - self.unit_centres()[None, :]
        return np.exp(-(d * d))

    def activations(self, x: np.ndarray) -> np.ndarray:
        """Eq. (28) for every grid node by the separable product, shape (nodes^m,)."""
        return grid_activations(self.factors(x))

    def centre_activation(self, x: np.ndarray) -> float:
        """Activation of a Gaussian at the range's midpoint (what other blocks see of this one)."""
        z = (np.asarray(x, dtype=float) - self.midpoint) / self.chi
        return float(np.exp(-(z @ z)))


class CrossGridRBF:
    """Gaussian basis over a concatenated input with one tensor sub-grid per block.

    Sub-grid ``b`` has ``blocks[b].n_nodes`` nodes whose centres are block ``b``'s grid, all
    other input coordinates at the midpoints of their ranges (see the module docstring).
    With a single block this is an ordinary full tensor grid.

    Parameters
    ----------
    blocks : sequence of GridSpec
        The input blocks in input order.
    """

    def __init__(self, blocks: Sequence[GridSpec]) -> None:
        if not blocks:
            raise InvalidInputError("CrossGridRBF needs at least one GridSpec block")
        self.blocks = tuple(blocks)
        sizes = [b.n_dims for b in self.blocks]
        edges = np.concatenate([[0], np.cumsum(sizes)])
        self.input_slices = tuple(slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True))
        counts = [b.n_nodes for b in self.blocks]
        node_edges = np.concatenate([[0], np.cumsum(counts)])
        self.node_slices = tuple(slice(int(a), int(b)) for a, b in zip(node_edges[:-1], node_edges[1:],
                                                                           strict=True))

    @property
    def n_inputs(self) -> int:
        """Length of the concatenated input."""
        return self.input_slices[-1].stop

    @property
    def n_nodes(self) -> int:
        """Total number of nodes (sum over the sub-grids)."""
        return self.node_slices[-1].stop

    def chi(self) -> np.ndarray:
        """Width per input dimension, shape (n_inputs,)."""
        return np.concatenate([b.chi for b in self.blocks])

    def centres(self) -> np.ndarray:
        """All node centres, shape (n_nodes, n_inputs)."""
        mid = np.concatenate([b.midpoint for b in self.blocks])
        out = np.tile(mid, (self.n_nodes, 1))
        for block, rows, cols in zip(self.blocks, self.node_slices, self.input_slices, strict=True):
            out[rows, cols] = block.centres()
        return out

    def activations(self, x: np.ndarray) -> np.ndarray:
        """Separable evaluation of eq. (28) at every node, shape (n_nodes,)."""
        x = np.asarray(x, dtype=float)
        parts = [x[cols] for cols in self.input_slices]
        centre = np.array([b.centre_activation(p) for b, p in zip(self.blocks, parts, strict=True)])
        out = []
        for index, (block, part) in enumerate(zip(self.blocks, parts, strict=True)):
            others = float(np.prod(np.delete(centre, index)))
            out.append(others * block.activations(part))
        return np.concatenate(out)

    def activations_plain(self, x: np.ndarray) -> np.ndarray:
        """Eq. (28) by distances to every centre (reference for :meth:`activations`)."""
        return gaussian_rbf(x, self.centres(), self.chi())


class AdaptiveRBFNetwork:
    """One estimate of eq. (41) with the update law of eq. (48) (plain, dense arithmetic).

    Output ``W^T (S kron u)``: ``sum_{k,j} S_k u_j W[k, j, :]`` (for a vector estimate ``u = 1``).

    Parameters
    ----------
    basis : CrossGridRBF
        The network's nodes.
    n_outputs : int
        Output dimension ``n`` (joints).
    matrix : bool, default False
        A matrix estimate (M, C: ``u`` has ``n`` entries) or a vector estimate (G, r: ``u = 1``).
    gamma, rho : float
        Adaptation gain ``Gamma`` (scalar times identity) and sigma-modification ``rho`` of eq. (48).

    Attributes
    ----------
    weights_ : ndarray of shape (n_nodes, n_multipliers, n_outputs)
        Current weights (``weights_[k, j, i] = W^paper[j N + k, i]``), zero after construction.
    """

    def __init__(self, basis: CrossGridRBF, n_outputs: int, matrix: bool = False,
                 gamma: float = 1.0, rho: float = 0.0) -> None:
        self.basis = basis
        self.n_outputs = int(n_outputs)
        self.matrix = bool(matrix)
        self.n_multipliers = self.n_outputs if self.matrix else 1
        self.gamma = float(gamma)
        self.rho = float(rho)
        self.weights_ = np.zeros((basis.n_nodes, self.n_multipliers, self.n_outputs))

    @property
    def n_weights(self) -> int:
        """Number of weights."""
        return int(self.weights_.size)

    def reset(self) -> None:
        """Weights back to zero (the paper's initialisation)."""
        self.weights_[...] = 0.0

    def _multiplier(self, u: np.ndarray | None) -> np.ndarray:
        if not self.matrix:
            return np.ones(1)
        return np.asarray(u, dtype=float)

    def output(self, s: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Estimate of eq. (41) times ``u``, shape (n_outputs,)."""
        return np.einsum("k,j,kji->i", s, self._multiplier(u), self.weights_)

    def update(self, s: np.ndarray, u: np.ndarray | None, e_v: np.ndarray, dt: float) -> None:
        """One explicit Euler step of eq. (48): ``W += dt * (-Gamma ((S kron u) e_v^T + rho W))``."""
        grad = np.einsum("k,j,i->kji", s, self._multiplier(u), e_v)
        self.weights_ += dt * (-self.gamma * (grad + self.rho * self.weights_))


# ----------------------------------------------------------------------------------------------
# The four estimates of eq. (39)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class NetworkConfig:
    """Sizes, widths and adaptation gains of the four RBF networks (eqs. 39-41, 48).

    Parameters
    ----------
    nodes : int, default 3
        Centres per input dimension (the paper: 3, so ``N = 3^n``).
    width : float, default 1.0
        Gaussian width ``chi`` in units of the centre spacing (neighbouring nodes overlap at
        ``exp(-1)``, the third node of a dimension still sees ``exp(-4)``).
    gamma_m, gamma_c, gamma_g, gamma_r : float
        Adaptation gains ``Gamma`` (scalar times identity) of eq. (48) for M, C, G, r.
    rho_m, rho_c, rho_g, rho_r : float
        sigma-modification constants ``rho`` of eq. (48).
    weight_dtype : {"float32", "float64"}, default "float32"
        Storage of the fast path's weights (the plain path is always float64).
    flush_every : int, default 32
        Fast path: pending rank-1 updates added to the weights every this many steps.
    joint_scale : float or sequence of n floats, default 1.0
        Per-joint learning factors ``Lambda`` (>= 0; not in the paper): every network learns joint
        ``i``'s column from ``Lambda_i e_v_i`` instead of ``e_v_i``, i.e. eq. (48) with ``e_v``
        replaced by ``Lambda e_v`` (``Lambda = 1``: the paper's law, bit for bit). The stability
        argument of eqs. (45)-(49) holds with ``V_2``'s weight terms divided column by column by
        ``Lambda_i`` (the ``rho`` term then reads ``rho / Lambda_i``). Why: ``Gamma`` is one matrix
        for all joints, so without it the joint that can carry the least adaptation gain sets the
        learning speed of every joint (:func:`envs.robot.controllers.designed_learning_rates`).
    """

    nodes: int = 3
    width: float = 1.0
    gamma_m: float = 2.0
    gamma_c: float = 2.0
    gamma_g: float = 20.0
    gamma_r: float = 20.0
    rho_m: float = 1e-3
    rho_c: float = 1e-3
    rho_g: float = 1e-3
    rho_r: float = 1e-3
    weight_dtype: str = "float32"
    flush_every: int = 32
    joint_scale: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        for name in ("gamma_m", "gamma_c", "gamma_g", "gamma_r", "rho_m", "rho_c", "rho_g", "rho_r"):
            check_number(f"network {name}", getattr(self, name), minimum=0.0)
        check_choice("weight_dtype", self.weight_dtype, ("float32", "float64"))
        object.__setattr__(self, "flush_every", check_int("flush_every", self.flush_every, minimum=1))
        scale = np.atleast_1d(np.asarray(self.joint_scale, dtype=float)) if not isinstance(self.joint_scale, str) \
            else np.array([np.nan])
        if scale.ndim != 1 or not np.all(np.isfinite(scale)) or np.any(scale < 0):
            raise InvalidInputError(f"network joint_scale must be a number or n numbers, finite and >= 0, "
                                    f"got {self.joint_scale!r}")
        object.__setattr__(self, "joint_scale", float(scale[0]) if np.ndim(self.joint_scale) == 0
                           else tuple(scale.tolist()))

    def gamma(self, network: str) -> float:
        """``Gamma`` of a network (``"M"``, ``"C"``, ``"G"`` or ``"r"``)."""
        return float(getattr(self, f"gamma_{network.lower()}"))

    def rho(self, network: str) -> float:
        """``rho`` of a network."""
        return float(getattr(self, f"rho_{network.lower()}"))


def input_blocks(joint_limits: np.ndarray, velocity_limits: np.ndarray, acceleration_limits: np.ndarray,
                 nodes: int = 3, width: float = 1.0) -> tuple[GridSpec, ...]:
    """The four input blocks' grids: theta within the joint limits, theta_dot and v_d within
    +-velocity limits, v_d_dot within +-acceleration limits (each ``(n,)``, rad, rad/s, rad/s^2)."""
    limits = np.asarray(joint_limits, dtype=float)
    if limits.ndim != 2 or limits.shape[1] != 2:
        raise InvalidInputError(f"joint_limits must have shape (n, 2), got {limits.shape}")
    n = limits.shape[0]
    vel = _vector("velocity_limits", velocity_limits, n)
    acc = _vector("acceleration_limits", acceleration_limits, n)
    for name, value in (("velocity_limits", vel), ("acceleration_limits", acc)):
        if np.any(value <= 0):
            raise InvalidInputError(f"{name} must be > 0, got {value.tolist()}")
    return (GridSpec(limits[:, 0], limits[:, 1], nodes, width), GridSpec(-vel, vel, nodes, width),
            GridSpec(-vel, vel, nodes, width), GridSpec(-acc, acc, nodes, width))


class _DynamicsNetworksBase:
    """Common construction and interface of the two implementations."""

    def __init__(self, blocks: Sequence[GridSpec], dt: float, config: NetworkConfig) -> None:
        if len(blocks) != 4:
            raise InvalidInputError(f"need the 4 input blocks {BLOCKS}, got {len(blocks)}")
        dims = {b.n_dims for b in blocks}
        if len(dims) != 1:
            raise InvalidInputError(f"input blocks must all have n dimensions, got {sorted(dims)}")
        self.dt = check_positive("dt", dt, unit="s")
        self.blocks = tuple(blocks)
        self.n = dims.pop()
        self.config = config
        self.bases = {name: CrossGridRBF([self.blocks[b] for b in NETWORK_BLOCKS[name]]) for name in NETWORKS}

    def shapes(self) -> dict[str, tuple[int, int, int]]:
        """Weight shape per network, ``(n_nodes, n_multipliers, n)``."""
        return {name: (self.bases[name].n_nodes, self.n if MATRIX_NETWORKS[name] else 1, self.n)
                for name in NETWORKS}

    @property
    def n_weights(self) -> int:
        """Total number of weights of the four networks."""
        return int(sum(np.prod(s) for s in self.shapes().values()))

    def column_norms(self, network: str = "G") -> np.ndarray:
        """Norms of the columns of the paper's weight matrix (e.g. ``W_G in R^{N x n}``), shape (n,)."""
        weights = self.weights(network)
        return np.sqrt(np.einsum("kji,kji->i", weights, weights))

    def weights(self, network: str) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError


class PlainDynamicsNetworks(_DynamicsNetworksBase):
    """M-hat, C-hat, G-hat, r-hat of eq. (41), transcribed directly (the reference implementation).

    Every step computes each network's activations by distances to all its centres and
    updates every weight by eq. (48). Same interface as :class:`FastDynamicsNetworks`.
    """

    def __init__(self, blocks: Sequence[GridSpec], dt: float, config: NetworkConfig | None = None) -> None:
        super().__init__(blocks, dt, config or NetworkConfig())
        self.networks = {name: AdaptiveRBFNetwork(self.bases[name], self.n, MATRIX_NETWORKS[name],
                                                  self.config.gamma(name), self.config.rho(name))
                         for name in NETWORKS}
        self._centres = {name: basis.centres() for name, basis in self.bases.items()}
        self._chi = {name: basis.chi() for name, basis in self.bases.items()}
        self._last: tuple | None = None

    def reset(self) -> None:
        """All weights back to zero."""
        for network in self.networks.values():
            network.reset()
        self._last = None

    def estimate(self, theta: np.ndarray, theta_dot: np.ndarray, v_d: np.ndarray,
                 v_d_dot: np.ndarray) -> np.ndarray:
        """Rows ``M-hat v_d_dot, C-hat v_d, G-hat, r-hat`` (N·m), shape (4, n), with the current weights."""
        x = np.concatenate([theta, theta_dot, v_d, v_d_dot])
        multipliers = {"M": v_d_dot, "C": v_d, "G": None, "r": None}
        s = {}
        for name in NETWORKS:
            cols = np.concatenate([np.arange(self.n * b, self.n * (b + 1)) for b in NETWORK_BLOCKS[name]])
            s[name] = gaussian_rbf(x[cols], self._centres[name], self._chi[name])
        self._last = (s, multipliers)
        return np.stack([self.networks[name].output(s[name], multipliers[name]) for name in NETWORKS])

    def update(self, e_v: np.ndarray) -> None:
        """Eq. (48) with the inputs of the last :meth:`estimate` and the velocity error ``e_v`` (rad/s)."""
        if self._last is None:
            raise InvalidInputError("call estimate() before update()")
        s, multipliers = self._last
        for name in NETWORKS:
            self.networks[name].update(s[name], multipliers[name], e_v, self.dt)

    def weights(self, network: str) -> np.ndarray:
        """Weights of one network, shape ``(n_nodes, n_multipliers, n)`` (a copy)."""
        return self.networks[network].weights_.copy()


class FastDynamicsNetworks(_DynamicsNetworksBase):
    """M-hat, C-hat, G-hat, r-hat of eq. (41) with the update law (48), organised for speed.

    Same arithmetic as :class:`PlainDynamicsNetworks` (see the module docstring for the
    organisation), run by the compiled kernels of :mod:`._kernels`; outputs agree to rounding
    with float64 storage.

    Activations: the n dimensions of a block are split into two groups (the first
    ``floor(n / 2)`` and the rest); the Gaussian factors of every dimension (``n x nodes``
    exponentials), the two groups' tables (their outer products: 27 and 81 values for
    n = 7) and the block's centre activation give the block's ``nodes^n`` activations as the
    outer product of the two tables.

    Parameters
    ----------
    blocks : sequence of 4 GridSpec
        Input blocks theta, theta_dot, v_d, v_d_dot (:func:`input_blocks`), same ``nodes``.
    dt : float
        Euler step of eq. (48) in s.
    config : NetworkConfig
    """

    #: Column order of each block's weight matrix (the kernels rely on it).
    _COLUMNS = {0: ("M", "C", "G", "r"), 1: ("r", "C"), 2: ("r",), 3: ("r",)}

    def __init__(self, blocks: Sequence[GridSpec], dt: float, config: NetworkConfig | None = None) -> None:
        super().__init__(blocks, dt, config or NetworkConfig())
        if len({b.nodes for b in self.blocks}) != 1:
            raise InvalidInputError("the fast path needs the same number of nodes per dimension in every block")
        n, nodes = self.n, self.blocks[0].nodes
        self._dtype = np.dtype(self.config.weight_dtype)
        N = self.blocks[0].n_nodes
        K = self.config.flush_every
        split = n // 2                                  # the larger group last: long inner loops
        n1, n2 = nodes ** split, nodes ** (n - split)
        beta = [1.0 - self.dt * self.config.gamma(m) * self.config.rho(m) for m in NETWORKS]
        if min(beta) <= 0:
            raise InvalidInputError("dt * gamma * rho must be < 1 for every network (explicit Euler of eq. 48)")
        # weights: one matrix per block, the networks' segments side by side (columns)
        self._segments: dict[tuple[str, int], slice] = {}
        widths = []
        for b in range(4):
            width = 0
            for name in self._COLUMNS[b]:
                cols = n * n if MATRIX_NETWORKS[name] else n
                self._segments[(name, b)] = slice(width, width + cols)
                width += cols
            widths.append(width)
        self._widths = widths
        pad = 64 // self._dtype.itemsize                # blocks start on 64-byte boundaries
        v_offsets, total = [], 0
        for w in widths:
            v_offsets.append(total)
            total += -(-N * w // pad) * pad
        raw = np.zeros(total + pad, dtype=self._dtype)
        shift = (-raw.ctypes.data % 64) // self._dtype.itemsize
        self._Vflat = raw[shift:shift + total]
        self._Vstore = [self._Vflat[o:o + N * w].reshape(w, N)          # as stored: (w, N), C-ordered
                        for o, w in zip(v_offsets, widths, strict=True)]
        self._V = [v.T for v in self._Vstore]                               # the same as (N, w) views
        self._P = np.zeros((4, K, N), dtype=self._dtype)               # activations of pending steps
        self._B = np.zeros(K * sum(widths), dtype=self._dtype)          # flush coefficients
        # sizes and offsets for the kernels
        ni = np.zeros(_kernels.NI_SIZE, dtype=np.int64)
        ni[_kernels.NI_N], ni[_kernels.NI_NODES], ni[_kernels.NI_SPLIT] = n, nodes, split
        ni[_kernels.NI_N1], ni[_kernels.NI_N2], ni[_kernels.NI_NN], ni[_kernels.NI_K] = n1, n2, N, K
        y_offsets = np.concatenate([[0], np.cumsum(widths)[:-1]])
        for b in range(4):
            ni[_kernels.NI_W + b] = widths[b]
            ni[_kernels.NI_VOFF + b] = v_offsets[b]
            ni[_kernels.NI_YOFF + b] = y_offsets[b]
        ni[_kernels.NI_YSIZE] = sum(widths)
        shapes = _kernels.nf_shapes(n, nodes, n1 + n2, K)
        sizes = [math.prod(s) for s in shapes]
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        ni[_kernels.NI_F:_kernels.NI_F + len(shapes)] = offsets
        self._nf = np.zeros(sum(sizes))
        self._f = [self._nf[o:o + size].reshape(shape)
                   for o, size, shape in zip(offsets, sizes, shapes, strict=True)]
        self._ni = ni
        self._f[_kernels.F_MID][...] = np.stack([b.midpoint for b in self.blocks])
        self._f[_kernels.F_CHI][...] = np.stack([b.chi for b in self.blocks])
        self._f[_kernels.F_UNIT][...] = self.blocks[0].unit_centres()
        self._f[_kernels.F_BETA][...] = beta
        self._f[_kernels.F_GAIN][...] = [self.dt * self.config.gamma(m) for m in NETWORKS]
        self._kernel = _kernels.kernel(self._dtype.name)
        # inputs and outputs of the kernel's ESTIMATE and UPDATE modes (the controller passes its own)
        self._io = np.zeros((_kernels.CF_ROWS, n))
        self._io_scalars = np.zeros(_kernels.CS_SIZE)
        self._io_counts = np.zeros(_kernels.CI_HEADER + 2 * n, dtype=np.int64)
        self._io_time = np.zeros(1)
        self.reset()

    @property
    def _alpha(self) -> np.ndarray:
        """Decay factors per network (``W = alpha V``), a view."""
        return self._f[_kernels.F_ALPHA]

    @property
    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(V, P, nf, ni, B)``: the networks' arguments of the compiled kernel (:func:`._kernels.kernel_py`)."""
        return self._Vflat, self._P, self._nf, self._ni, self._B

    def _call(self, mode: int, x0: np.ndarray, x1: np.ndarray, x2: np.ndarray, x3: np.ndarray) -> int:
        return self._kernel(mode, x0, x1, x2, x3, x3, self._io_time, self._io, self._io_scalars, self._io_counts,
                            self._Vflat, self._P, self._nf, self._ni, self._B)

    def reset(self) -> None:
        """All weights back to zero, no pending update."""
        self._Vflat[...] = 0.0
        self._alpha[...] = 1.0
        self._ni[_kernels.NI_PENDING] = 0
        self._ni[_kernels.NI_READY] = 0

    @staticmethod
    def _input(name: str, value: np.ndarray, n: int) -> np.ndarray:
        array = np.ascontiguousarray(value, dtype=float)
        if array.shape != (n,):
            raise InvalidInputError(f"{name} must have shape ({n},), got {array.shape}")
        return array

    def estimate(self, theta: np.ndarray, theta_dot: np.ndarray, v_d: np.ndarray,
                 v_d_dot: np.ndarray) -> np.ndarray:
        """Rows ``M-hat v_d_dot, C-hat v_d, G-hat, r-hat`` (N·m), shape (4, n), with the current weights.

        Inputs (each (n,), arrays or sequences): rad, rad/s, rad/s, rad/s^2.
        """
        n = self.n
        inputs = [self._input(name, value, n) for name, value in zip(BLOCKS, (theta, theta_dot, v_d, v_d_dot),
                                                                      strict=True)]
        self._call(_kernels.ESTIMATE, *inputs)
        return self._io[_kernels.CF_COMP:_kernels.CF_COMP + 4].copy()

    def update(self, e_v: np.ndarray) -> None:
        """Eq. (48) with the inputs of the last :meth:`estimate` and the velocity error ``e_v`` (rad/s)."""
        if not self._ni[_kernels.NI_READY]:
            raise InvalidInputError("call estimate() before update()")
        e_v = self._input("e_v", e_v, self.n)
        if self._call(_kernels.UPDATE, e_v, e_v, e_v, e_v) == _kernels.FULL:
            self.flush()

    def _coefficients(self) -> list[np.ndarray]:
        """Rows of the pending updates per block, ``(k, w_b)`` views of the flush buffer."""
        k = int(self._ni[_kernels.NI_PENDING])
        x = self._io_time
        self._call(_kernels.COEFFICIENTS, x, x, x, x)
        views, start = [], 0
        for w in self._widths:
            views.append(self._B[start:start + k * w].reshape(k, w))
            start += k * w
        return views

    def flush(self) -> None:
        """Add the pending rank-1 updates to the stored weights (``V_b += B_b^T P_b``, one compiled
        call for the four blocks); then renormalise decay factors below 1e-6."""
        if not self._ni[_kernels.NI_PENDING]:
            return
        x = self._io_time
        self._call(_kernels.FLUSH, x, x, x, x)
        alpha = self._alpha
        for net in range(4):
            if alpha[net] < 1e-6:                                       # renormalise: W = alpha V
                name = NETWORKS[net]
                for b in NETWORK_BLOCKS[name]:
                    self._V[b][:, self._segments[(name, b)]] *= alpha[net]
                alpha[net] = 1.0

    def weights(self, network: str) -> np.ndarray:
        """Weights of one network, shape ``(n_nodes, n_multipliers, n)`` (float64 copy).

        Includes the pending updates without flushing them, so reading the weights never
        changes the arithmetic of later steps.
        """
        net, k = NETWORKS.index(network), int(self._ni[_kernels.NI_PENDING])
        p = self.n if MATRIX_NETWORKS[network] else 1
        coefficients = self._coefficients() if k else None
        parts = []
        for b in NETWORK_BLOCKS[network]:
            seg = self._segments[(network, b)]
            part = self._V[b][:, seg].astype(float)
            if coefficients is not None:
                part += self._P[b, :k].T.astype(float) @ coefficients[b][:, seg].astype(float)
            parts.append(part.reshape(-1, p, self.n))
        return self._alpha[net] * np.concatenate(parts)
