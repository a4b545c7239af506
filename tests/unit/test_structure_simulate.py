"""imod.structure.simulate: the lifted modal simulator against scipy.signal.dlsim (the per-sample recursion).

Covers every state class of the simulator (complex modes scanned in cache-sized panels, fast modes as an FIR,
general 2x2 blocks: defective rigid-body and overdamped pairs), identically-zero outputs (skipped and returned as
zeros), record lengths that are no multiple of the chunk or the panel, batches of input histories (equal to the
loop), the returned layout and the bad-input errors.
"""

import numpy as np
import pytest
from scipy.signal import dlsim

import imod.structure.simulate as simmod
from imod.structure.simulate import ModalSimulator, real_modal_form, simulate
from imod.structure.smi import modal_state_space, zoh_block_diagonal

DT_S = 2.5e-4            # 4 kHz, the UT structure sample rate (config/config.yaml)


def _ref(Ad, Bd, C, D, u):
    """dlsim outputs (p, N)."""
    return dlsim((Ad, Bd, C, D, 1.0), u.T)[1].T.reshape(C.shape[0], -1)


def _rel(y, ref):
    """Largest |y - ref| relative to each output's largest |ref| (the benchmark's measure)."""
    scale = np.abs(ref).max(axis=1, keepdims=True)
    return float(np.max(np.abs(y - ref) / np.where(scale > 0, scale, 1.0)))


def _modal(rng, n_modes=30, m=3, p=5, zeta=0.02):
    f = np.sort(rng.uniform(2, 400, n_modes))
    A, B, C, D = modal_state_space(f, zeta, rng.normal(size=(n_modes, m)), rng.normal(size=(p, n_modes)))
    Ad, Bd = zoh_block_diagonal(A, B, DT_S)
    return Ad, Bd, C, rng.normal(size=(p, m)) * 1e-3


def _dense_with_fast_pole(rng, n_slow=16, m=3, p=7):
    """Dense realisation of lightly damped pairs plus a real pole at 3e-3 per sample and one at exactly 0."""
    Ad, Bd, C, D = _modal(rng, n_slow, m, p)
    n = Ad.shape[0] + 2
    A = np.zeros((n, n))
    A[:-2, :-2] = Ad
    A[-2, -2], A[-1, -1] = 3e-3, 0.0
    B = np.vstack([Bd, rng.normal(size=(2, m))])
    Cf = np.hstack([C, rng.normal(size=(p, 2))])
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q.T @ A @ Q, Q.T @ B, Cf @ Q, D


def test_block_and_dense_paths_match_dlsim_for_ragged_lengths_and_chunks():
    rng = np.random.default_rng(11)
    Ad, Bd, C, D = _modal(rng)
    u = rng.normal(size=(3, 2501))                          # no multiple of any chunk length below
    ref = _ref(Ad, Bd, C, D, u)
    for chunk in (1, 3, 8, 13):
        sim = ModalSimulator(Ad, Bd, C, D, chunk=chunk)
        assert sim.path == "block" and sim.ng == 0
        assert _rel(sim.simulate(u), ref) < 1e-9
    for N in (1, 5, 17):                                     # shorter than a chunk / a few chunks
        assert _rel(ModalSimulator(Ad, Bd, C, D).simulate(u[:, :N]), ref[:, :N]) < 1e-9
    Q, _ = np.linalg.qr(rng.normal(size=Ad.shape))
    dense = (Q.T @ Ad @ Q, Q.T @ Bd, C @ Q, D)
    sim = ModalSimulator(*dense)
    assert sim.path == "transformed"
    assert _rel(sim.simulate(u), _ref(*dense, u)) < 1e-9
    assert _rel(simulate(*dense, u, chunk=5), _ref(*dense, u)) < 1e-9


def test_many_panels_and_one_panel_agree_with_dlsim(monkeypatch):
    rng = np.random.default_rng(12)
    Ad, Bd, C, D = _modal(rng, zeta=0.005)                   # lightly damped: long memory across panels
    u = rng.normal(size=(3, 6007))
    ref = _ref(Ad, Bd, C, D, u)
    for rows, min_chunks in ((3, 1), (64, 1), (100000, 100000)):   # 3-chunk panels ... a single panel
        monkeypatch.setattr(simmod, "PANEL_ROWS", rows)
        monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", min_chunks)
        assert _rel(ModalSimulator(Ad, Bd, C, D).simulate(u), ref) < 1e-9


def test_strongly_damped_slow_mode_limits_the_panel_and_stays_exact(monkeypatch):
    rng = np.random.default_rng(13)
    Ad, Bd, C, D = _modal(rng, n_modes=6, zeta=0.7)         # |mu| per 8-sample chunk down to ~0.03
    sim = ModalSimulator(Ad, Bd, C, D)
    amin = np.abs(sim.mu[:sim.nzs]).min()
    assert amin < 0.1 and sim.P_max == int(simmod.RANGE_DECADES / -np.log10(amin))
    monkeypatch.setattr(simmod, "PANEL_ROWS", 100000)
    monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", 100000)
    u = rng.normal(size=(3, 40000))                          # 5000 chunks > P_max: several panels
    assert 5000 > sim.P_max
    assert _rel(sim.simulate(u), _ref(Ad, Bd, C, D, u)) < 1e-9


def test_fast_real_poles_are_an_fir_and_zero_outputs_stay_zero():
    rng = np.random.default_rng(14)
    Ad, Bd, C, D = _dense_with_fast_pole(rng)
    C[2:4] = 0.0
    D[2:4] = 0.0                                             # two identically-zero outputs inside the block
    sim = ModalSimulator(Ad, Bd, C, D)
    assert sim.path == "transformed"
    assert sim.nz - sim.nzs == 2 and 1 <= sim.nfir <= simmod.QMAX_FIR   # 3e-3^8 and 0: FIR modes
    assert list(sim.rows) == [0, 1, 4, 5, 6] and sim._wrap == (4, 2)     # one cyclic run: strided spread
    u = rng.normal(size=(3, 3001))
    y = sim.simulate(u)
    assert _rel(y, _ref(Ad, Bd, C, D, u)) < 1e-9
    assert not np.any(y[2:4])
    C[5] = 0.0
    D[5] = 0.0                                               # two gaps: the per-run spread
    sim = ModalSimulator(Ad, Bd, C, D)
    assert sim._wrap is None and len(sim._runs) == 3
    y = sim.simulate(u)
    assert _rel(y, _ref(Ad, Bd, C, D, u)) < 1e-9 and not np.any(y[[2, 3, 5]])


def test_general_blocks_rigid_body_and_overdamped_match_dlsim():
    rng = np.random.default_rng(15)
    Ad, Bd, C, D = _modal(rng, n_modes=10)
    rigid = np.array([[1.0, DT_S], [0.0, 1.0]])              # ZOH of a free rigid-body mode: defective
    over = np.array([[0.95, 0.01], [0.002, 0.9]])            # real eigenvalue pair (overdamped)
    n = Ad.shape[0] + 5
    A = np.zeros((n, n))
    A[:-5, :-5] = Ad
    A[-5:-3, -5:-3], A[-3:-1, -3:-1], A[-1, -1] = rigid, over, 0.5
    B = np.vstack([Bd, rng.normal(size=(5, 3))])
    Cg = np.hstack([C, rng.normal(size=(C.shape[0], 5))])
    sim = ModalSimulator(A, B, Cg, D)
    assert sim.path == "block" and sim.ng == 2
    u = rng.normal(size=(3, 4003)) - 0.3                     # nonzero mean: the rigid mode drifts
    ref = _ref(A, B, Cg, D, u)
    assert _rel(sim.simulate(u), ref) < 1e-9
    ub = np.stack([u, -2 * u])
    assert _rel(sim.simulate(ub)[1], -2 * ref) < 1e-9


def test_batch_equals_loop_and_keeps_the_layout():
    rng = np.random.default_rng(16)
    for Ad, Bd, C, D in (_modal(rng), _dense_with_fast_pole(rng)):
        sim = ModalSimulator(Ad, Bd, C, D)
        ub = rng.normal(size=(8, Bd.shape[1], 2999))        # e.g. 8 telescope arms of one type
        yb = sim.simulate(ub)
        loop = np.stack([sim.simulate(x) for x in ub])
        assert yb.shape == (8, C.shape[0], 2999)
        assert np.abs(yb - loop).max() <= 1e-12 * np.abs(loop).max()
        y = sim.simulate(ub[3])
        assert y.shape == (C.shape[0], 2999) and y.flags.f_contiguous   # transposed view of (N, p)
        assert np.abs(simulate(Ad, Bd, C, D, ub[:2]) - loop[:2]).max() <= 1e-12 * np.abs(loop).max()


def test_real_modal_form_is_a_similarity():
    rng = np.random.default_rng(17)
    Ad, Bd, C, D = _dense_with_fast_pole(rng)
    Am, Bm, Cm = real_modal_form(Ad, Bd, C)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Am)), np.sort_complex(np.linalg.eigvals(Ad)),
                               atol=1e-12)
    z = np.exp(0.3j)                                         # transfer function at one frequency is invariant
    G = C @ np.linalg.solve(z * np.eye(len(Ad)) - Ad, Bd)
    Gm = Cm @ np.linalg.solve(z * np.eye(len(Am)) - Am, Bm)
    np.testing.assert_allclose(Gm, G, rtol=1e-10, atol=1e-12 * np.abs(G).max())


def test_bad_inputs_name_the_argument():
    rng = np.random.default_rng(18)
    Ad, Bd, C, D = _modal(rng, n_modes=4)
    sim = ModalSimulator(Ad, Bd, C, D)
    with pytest.raises(ValueError, match=r"u has 2 inputs.*the system 3"):
        sim.simulate(np.zeros((2, 10)))
    with pytest.raises(ValueError, match=r"u has shape \(10,\), expected \(m, N\) or \(batch, m, N\)"):
        sim.simulate(np.zeros(10))
    with pytest.raises(ValueError, match=r"chunk is 0, expected a positive integer"):
        ModalSimulator(Ad, Bd, C, D, chunk=0)
    with pytest.raises(ValueError, match=r"Bd has shape \(7, 3\), expected \(8, m\)"):
        ModalSimulator(Ad, Bd[:7], C, D)
    with pytest.raises(ValueError, match=r"D has shape \(5, 2\), expected \(5, 3\)"):
        ModalSimulator(Ad, Bd, C, D[:, :2])
    J = np.array([[0.9, 1.0, 0, 0], [0, 0.9, 0, 0], [0, 0, 0.5, 0.2], [0, 0, -0.2, 0.5]])   # a Jordan block
    Q, _ = np.linalg.qr(rng.normal(size=(4, 4)))             # densely mixed: the modal transform is singular
    with pytest.raises(ValueError, match=r"Ad is \(near\) defective: modal transform condition number"):
        ModalSimulator(Q.T @ J @ Q, Q.T @ np.ones((4, 1)), np.ones((1, 4)), np.zeros((1, 1)))


@pytest.mark.parametrize("threads", [1, 2])
def test_discarded_preroll_equals_the_tail_of_the_full_run(monkeypatch, threads):
    """discard = k (panels before k get states only) returns samples k.. of the full run, for k at, before and
    inside panel boundaries and with the output stage on one or two threads. The state after the discarded panels
    comes from a coarser summation (``_state_at``), so the tail equals the full run to rounding (1e-13), not bitwise;
    both match dlsim to 1e-9."""
    rng = np.random.default_rng(21)
    Ad, Bd, C, D = _dense_with_fast_pole(rng)
    u = rng.normal(size=(2, 3, 5003))
    monkeypatch.setattr(simmod, "PANEL_ROWS", 64)
    monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", 1)
    monkeypatch.setattr(simmod, "OUTPUT_THREADS", threads)
    sim = ModalSimulator(Ad, Bd, C, D)
    full = sim.simulate(u)
    ref = np.stack([_ref(Ad, Bd, C, D, ub) for ub in u])
    assert max(_rel(full[b], ref[b]) for b in range(2)) < 1e-9
    for k in (0, 1, 255, 256, 257, 4000, 5003):
        tail = sim.simulate(u, discard=k)
        assert tail.shape == (2, C.shape[0], 5003 - k)
        if k < 5003:
            assert _rel(tail, full[..., k:]) < 1e-13
            assert max(_rel(tail[b], ref[b][:, k:]) for b in range(2)) < 1e-9
    with pytest.raises(ValueError, match="discard = 5004"):
        sim.simulate(u, discard=5004)


@pytest.mark.parametrize("threads", [1, 2])
def test_state_major_layout_equals_time_major(monkeypatch, threads):
    """layout="state" is C-contiguous (batch, p, N) with the same values as the time-major view, bitwise (same
    GEMMs, only the copy differs), identically-zero outputs zero, for several discards and panel sizes."""
    rng = np.random.default_rng(5)
    Ad, Bd, C, D = _dense_with_fast_pole(rng)
    C, D = C.copy(), D.copy()
    C[[0, 2]] = 0.0                          # two identically-zero outputs: the run/gap copy path
    D[[0, 2]] = 0.0
    u = rng.normal(size=(3, Bd.shape[1], 3001))
    monkeypatch.setattr(simmod, "PANEL_ROWS", 64)
    monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", 1)
    monkeypatch.setattr(simmod, "OUTPUT_THREADS", threads)
    sim = ModalSimulator(Ad, Bd, C, D)
    assert sim.rows.size == C.shape[0] - 2
    for k in (0, 7, 256, 2999):
        yt = sim.simulate(u, discard=k)
        ys = sim.simulate(u, discard=k, layout="state")
        assert ys.flags.c_contiguous and ys.shape == (3, C.shape[0], 3001 - k)
        np.testing.assert_array_equal(ys, yt)
        assert not ys[:, [0, 2]].any()
    y1 = sim.simulate(u[0], layout="state")
    assert y1.flags.c_contiguous and y1.shape == (C.shape[0], 3001)
    np.testing.assert_array_equal(y1, sim.simulate(u[0]))
    with pytest.raises(ValueError, match="layout = 'columns'"):
        sim.simulate(u, layout="columns")



@pytest.mark.parametrize("threads", [1, 2])
def test_moments_are_the_sums_of_the_returned_outputs(monkeypatch, threads):
    """``moments=True`` (issue 17: the integrated model's structure rms without a pass over its 113 MB result): per
    output the sum and the sum of squares of exactly the returned samples (after any discard, incl. a discard
    inside a panel), to rounding of the summation order; identically-zero outputs 0; the same values on 1 and 2
    threads; the outputs themselves bitwise those of a call without moments; time-major layout refused."""
    rng = np.random.default_rng(8)
    Ad, Bd, C, D = _dense_with_fast_pole(rng)
    C, D = C.copy(), D.copy()
    C[2], D[2] = 0.0, 0.0
    u = rng.normal(size=(3, Bd.shape[1], 3001))
    monkeypatch.setattr(simmod, "PANEL_ROWS", 64)
    monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", 1)
    sim = ModalSimulator(Ad, Bd, C, D)
    for k in (0, 7, 300, 2999):
        y, s1, s2 = sim.simulate(u, discard=k, layout="state", moments=True, threads=threads)
        np.testing.assert_array_equal(y, sim.simulate(u, discard=k, layout="state", threads=threads))
        scale = np.abs(y).max() * y.shape[-1]
        np.testing.assert_allclose(s1, y.sum(axis=-1), rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(s2, (y * y).sum(axis=-1), rtol=1e-13, atol=0)
        assert not s1[:, 2].any() and not s2[:, 2].any()
        other = sim.simulate(u, discard=k, layout="state", moments=True, threads=3 - threads)
        np.testing.assert_array_equal(s1, other[1])
        np.testing.assert_array_equal(s2, other[2])
    y1, a, b = sim.simulate(u[0], layout="state", moments=True)
    assert a.shape == b.shape == (C.shape[0],)
    np.testing.assert_allclose(b, (y1 * y1).sum(axis=-1), rtol=1e-13)
    with pytest.raises(ValueError, match="moments=True needs layout='state'"):
        sim.simulate(u, moments=True)


def test_discard_and_state_layout_with_general_blocks_and_fast_modes(monkeypatch):
    """A block-diagonal plant with a rigid-body (defective) block and a real pair (general 2x2 blocks, scanned
    separately), a rotation block, a slow and an FIR-fast real pole: the coarse preroll state (_state_at) plus the
    general-block scan reproduce dlsim after any discard, in both layouts."""
    rng = np.random.default_rng(3)
    A = np.zeros((8, 8))
    A[0:2, 0:2] = [[1.0, 1e-3], [0.0, 1.0]]
    A[2:4, 2:4] = [[0.9, 0.05], [0.02, 0.8]]
    th, r = 0.3, 0.99
    A[4:6, 4:6] = r * np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    A[6, 6], A[7, 7] = 0.5, 1e-9
    B, C, D = rng.normal(size=(8, 2)), rng.normal(size=(3, 8)), rng.normal(size=(3, 2))
    u = rng.normal(size=(2, 2, 3001)) * 1e-2
    monkeypatch.setattr(simmod, "PANEL_ROWS", 64)
    monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", 1)
    sim = ModalSimulator(A, B, C, D)
    assert sim.ng == 2 and sim.nfir > 0
    ref = np.stack([_ref(A, B, C, D, ub) for ub in u])
    for k in (0, 300, 512, 1500, 2999):
        for layout in ("time", "state"):
            y = sim.simulate(u, discard=k, layout=layout)
            assert max(_rel(y[b], ref[b][:, k:]) for b in range(2)) < 1e-12


def test_threads_argument_is_bitwise_the_module_default(monkeypatch):
    """``simulate(threads=k)`` overrides :data:`OUTPUT_THREADS` for that call only (the module default is 1) and
    gives the same outputs bit for bit on 1, 2 and 3 threads (the same GEMM per panel)."""
    import os

    rng = np.random.default_rng(9)
    Ad, Bd, C, D = _dense_with_fast_pole(rng)
    u = rng.normal(size=(2, Bd.shape[1], 4001))
    monkeypatch.setattr(simmod, "PANEL_ROWS", 64)
    monkeypatch.setattr(simmod, "PANEL_MIN_CHUNKS", 1)
    sim = ModalSimulator(Ad, Bd, C, D)
    one = sim.simulate(u, discard=300, layout="state", threads=1)
    for k in (2, 3):
        assert np.array_equal(sim.simulate(u, discard=300, layout="state", threads=k), one)
    assert np.array_equal(sim.simulate(u, discard=300, layout="state"), one)
    assert simmod.OUTPUT_THREADS == int(os.environ.get("IMOD_OUTPUT_THREADS", 1))
