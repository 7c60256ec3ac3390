"""Speed and reliability of rlbook.dqn.train_dqn on CartPole-v1 (chapter 5).

For each seed (default 0-4) trains ``DQNConfig()`` (the tuned defaults) and prints
the wall time, the training env steps, the env steps of the early-stop checks, the
episodes, and the greedy evaluation of the protocol (:mod:`rlbook.evaluation`): 100
episodes on ``eval_seeds(seed)``, used by no training run and no early-stop check.
A seed *solves* CartPole-v1 when their mean return is >= 475. To compare wall times
between learners, use ``benchmarks/bench_learners.py`` (interleaved runs).

The bar: at least 4 of 5 seeds solve it within 100 000 env steps with a median wall
time <= 60 s on a 2-core machine where ``python -m timeit "sum(range(1000000))"``
takes about 25 ms (the script prints that figure; scale by it elsewhere). The goal:
5 of 5, within 50 000 steps, median <= 20 s.

``--peer sb3`` also trains Stable-Baselines3's DQN with the rl-baselines3-zoo
settings for CartPole-v1 on the same seeds, in the same run, evaluated the same
way, and prints the ratios. It is not a dependency of the course; install it with
``pip install stable-baselines3`` (it pulls in PyTorch: on a machine without a
GPU, install a CPU build of torch first). ``--threads`` needs ``threadpoolctl``.

``--micro`` times one DQN update instead (the defaults: 64x64 ReLU, batch 64,
float32, Double-DQN target, Huber loss, gradient clipping, Adam) against the same
maths in bare, preallocated numpy, the two interleaved in one run, and prints the
medians of single updates, their ratio, the forward + backward + Adam part alone,
one 64x64 matmul, and the calibration before and after. Both sides start from the
same weights and draw the same batches, so it also checks they end with
bit-identical weights.

``--against DIR`` times ``train_dqn`` (``DQNConfig()``) of this checkout against
that of another checkout of rlbook in ``DIR`` (a worktree of an earlier commit,
say), each seed in a fresh subprocess with ``PYTHONPATH`` set to the checkout, the
two interleaved (the order alternates per seed), and prints the wall and CPU
times per seed, their ratios, and whether both runs gave bit-identical histories
and final weights.

Run from the repository root::

    python benchmarks/bench_dqn.py [--seeds 0-4] [--threads 1] [--peer sb3]
    python benchmarks/bench_dqn.py --micro [--reps 3000]
    python benchmarks/bench_dqn.py --against ../other-checkout [--seeds 0-2]
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from rlbook.dqn import DQNAgent, DQNConfig, ReplayBuffer, train_dqn
from rlbook.evaluation import SOLVED_RETURN, eval_seeds, evaluate_greedy
from rlbook.nn import Adam
from rlbook.timing import calibration_line

SOLVED = SOLVED_RETURN

#: rl-baselines3-zoo hyperparams/dqn.yml, CartPole-v1
SB3_ZOO = dict(
    learning_rate=2.3e-3,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=10,
    train_freq=256,
    gradient_steps=128,
    exploration_fraction=0.16,
    exploration_final_eps=0.04,
    policy_kwargs=dict(net_arch=[256, 256]),
)
SB3_STEPS = 50_000


def parse_seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(v) for v in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(v) for v in text.split(",")]


def final_eval(agent, seed: int) -> float:
    env = gym.make("CartPole-v1")
    return evaluate_greedy(agent, env, eval_seeds(seed)).mean_return


def run_rlbook(seed: int, config: DQNConfig) -> dict:
    start = time.perf_counter()
    run = train_dqn(gym.make("CartPole-v1"), config, seed=seed)
    wall = time.perf_counter() - start
    h = run.history
    return dict(
        wall=wall,
        steps=h.attrs["env_steps"],
        eval_steps=h.attrs["eval_steps"],
        episodes=len(h),
        eval=final_eval(run.agent, seed),
    )


class _SB3Agent:
    """``greedy_action`` for a trained Stable-Baselines3 model."""

    def __init__(self, model) -> None:
        self.model = model

    def greedy_action(self, state) -> int:
        action, _ = self.model.predict(np.asarray(state), deterministic=True)
        return int(action)


def run_sb3(seed: int, threads: int | None = None) -> dict:
    import torch
    from stable_baselines3 import DQN

    if threads is not None:  # threadpoolctl bounds BLAS, not torch's own threads
        torch.set_num_threads(threads)

    env = gym.make("CartPole-v1")
    start = time.perf_counter()
    model = DQN("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **SB3_ZOO)
    model.learn(total_timesteps=SB3_STEPS)
    wall = time.perf_counter() - start
    episodes = len(model.ep_info_buffer) if model.ep_info_buffer is not None else 0
    return dict(
        wall=wall,
        steps=SB3_STEPS,
        eval_steps=0,
        episodes=episodes,  # SB3 keeps the last 100 only
        eval=final_eval(_SB3Agent(model), seed),
    )


def report(name: str, rows: dict[int, dict]) -> None:
    print(f"\n{name}")
    print(
        f"{'seed':>4} {'wall s':>7} {'env steps':>9} {'eval steps':>10} "
        f"{'episodes':>8} {'eval':>6} solved"
    )
    for seed, r in rows.items():
        print(
            f"{seed:>4} {r['wall']:7.1f} {r['steps']:9d} {r['eval_steps']:10d} "
            f"{r['episodes']:8d} {r['eval']:6.1f} {r['eval'] >= SOLVED}"
        )
    walls = [r["wall"] for r in rows.values()]
    solved = sum(r["eval"] >= SOLVED for r in rows.values())
    print(
        f"solved {solved}/{len(rows)}, median wall {statistics.median(walls):.1f} s, "
        f"max env steps {max(r['steps'] for r in rows.values())}"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-4")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="limit BLAS threads (threadpoolctl) and the peer's torch threads",
    )
    p.add_argument("--peer", choices=["sb3"], default=None)
    p.add_argument("--micro", action="store_true", help="time one DQN update")
    p.add_argument("--against", default=None, help="another rlbook checkout")
    p.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--reps", type=int, default=3000, help="--micro: repetitions")
    args = p.parse_args()
    if args.micro:
        micro(args.reps)
        return
    if args.one is not None:  # the subprocess of --against
        print(json.dumps(one_run(args.one)))
        return
    if args.against is not None:
        against(Path(args.against), parse_seeds(args.seeds))
        return
    seeds = parse_seeds(args.seeds)

    limiter = None
    if args.threads is not None:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            p.error("--threads needs threadpoolctl (pip install threadpoolctl)")
        limiter = threadpool_limits(args.threads)
    print(calibration_line())
    print(f"BLAS threads: {'default' if args.threads is None else args.threads}")
    ours = {s: run_rlbook(s, DQNConfig()) for s in seeds}
    report("rlbook.dqn.train_dqn, DQNConfig()", ours)
    if args.peer == "sb3":
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            print(
                "\n--peer sb3: stable-baselines3 is not installed (pip install "
                "stable-baselines3, after a CPU build of torch on a machine "
                "without a GPU)"
            )
        else:
            peer = {s: run_sb3(s, args.threads) for s in seeds}
            report(f"Stable-Baselines3 DQN, zoo settings, {SB3_STEPS} steps", peer)
            ratio = statistics.median(r["wall"] for r in peer.values()) / (
                statistics.median(r["wall"] for r in ours.values())
            )
            print(f"\nmedian wall time SB3 / rlbook: {ratio:.1f}x")
    print(f"\nafter the runs: {calibration_line()}")
    if limiter is not None:
        limiter.unregister()


# --------------------------------------------------------------------------- micro

MICRO_CAPACITY = 10_000  # transitions in the buffer the micro-benchmark samples


def micro_setup(seed: int = 0):
    """A DQN agent with the default config and a buffer of random transitions."""
    cfg = DQNConfig()
    rng = np.random.default_rng(seed)
    agent = DQNAgent(4, 2, cfg, rng=rng)
    buffer = ReplayBuffer(MICRO_CAPACITY, 4, rng=rng, dtype=agent.dtype)
    data = np.random.default_rng(seed + 1)
    for _ in range(MICRO_CAPACITY):
        s, s2 = data.normal(size=4), data.normal(size=4)
        end = bool(data.random() < 0.05)
        buffer.add(s, int(data.integers(2)), 1.0, s2, end, False)
    agent.q_target.flat[:] += 0.01 * data.standard_normal(agent.q.flat.size)
    return agent, buffer


def _layer_views(flat: np.ndarray, shapes: list) -> list:
    """``[(W1, b1), (W2, b2), ...]`` as views of one vector laid out like MLP.flat."""
    views, o = [], 0
    for shape in shapes:
        n = int(np.prod(shape))
        views.append(flat[o : o + n].reshape(shape))
        o += n
    return list(zip(views[::2], views[1::2], strict=True))


class BareDQN:
    """The full DQN update in bare numpy: every array allocated once, no checks.

    The same operations in the same order as rlbook's (``Z = X W + b``, ReLU as
    ``Z * [Z > 0]``, Double-DQN target, Huber, global-norm clip, Adam), so it
    reaches bit-identical weights; it exists to show how far from this floor the
    library is.
    """

    def __init__(self, agent: DQNAgent, buffer: ReplayBuffer, seed: int) -> None:
        cfg = agent.config
        self.gamma, self.delta = cfg.gamma, cfg.huber_delta
        self.max_norm, self.lr = cfg.max_grad_norm, cfg.lr
        self.b1, self.b2, self.eps = 0.9, 0.999, 1e-8
        self.buf, self.size = buffer, len(buffer)
        self.rng = np.random.default_rng(seed)  # a copy of the buffer's stream
        self.rng.bit_generator.state = buffer.rng.bit_generator.state
        B, f = cfg.batch_size, agent.dtype
        sizes = agent.q.sizes
        self.flat, self.tflat = agent.q.flat.copy(), agent.q_target.flat.copy()
        shapes = [p.shape for p in agent.q.params.values()]  # W1, b1, W2, b2, ...
        self.g = np.zeros_like(self.flat)
        self.W, self.Wt, self.G = (
            _layer_views(x, shapes) for x in (self.flat, self.tflat, self.g)
        )
        self.m, self.v = np.zeros_like(self.flat), np.zeros_like(self.flat)
        self.tmp = np.empty_like(self.flat)
        self.t = 0
        e = np.empty
        self.S, self.S2 = e((B, sizes[0]), f), e((B, sizes[0]), f)
        self.A, self.R, self.T = e(B, np.int64), e(B, f), e(B, f)
        self.Z = [e((B, n), f) for n in sizes[1:]]  # online layers on s (cached)
        self.M = [e((B, n), bool) for n in sizes[1:-1]]  # their ReLU masks
        self.P = [e((B, n), f) for n in sizes[1:]]  # predictions on s'
        self.Pt = [e((B, n), f) for n in sizes[1:]]
        self.D = [e((B, n), f) for n in sizes[1:]]  # dL/dZ per layer
        self.rows_nA = np.arange(B) * sizes[-1]
        self.idx, self.y = e(B, np.int64), e(B, f)
        self.diff, self.a, self.quad = e(B, f), e(B, f), e(B, f)

    def forward(self, W, X, Z, M=None):
        """Z[i] = act(Z[i-1] W_i + b_i), written into the preallocated Z."""
        x = X
        for i, (Wi, bi) in enumerate(W):
            np.matmul(x, Wi, out=Z[i])
            Z[i] += bi
            if i < len(W) - 1:
                if M is None:
                    np.maximum(Z[i], 0, out=Z[i])
                else:
                    np.greater(Z[i], 0, out=M[i])
                    np.multiply(Z[i], M[i], out=Z[i])
            x = Z[i]
        return x

    def sample(self) -> None:
        buf = self.buf
        idx = self.rng.integers(0, self.size, size=len(self.A))
        np.take(buf.obs, idx, axis=0, out=self.S)
        np.take(buf.action, idx, out=self.A)
        np.take(buf.reward, idx, out=self.R)
        np.take(buf.next_obs, idx, axis=0, out=self.S2)
        np.take(buf.terminated, idx, out=self.T)

    def target(self) -> None:
        q_bar = self.forward(self.Wt, self.S2, self.Pt)
        a_star = self.forward(self.W, self.S2, self.P).argmax(axis=1)
        np.add(self.rows_nA, a_star, out=self.idx)
        y = self.y
        np.subtract(1.0, self.T, out=y)
        y *= self.gamma
        y *= q_bar.reshape(-1)[self.idx]
        y += self.R

    def fit(self) -> float:
        """Forward with caches, Huber, backward, clip, Adam; returns the loss."""
        q = self.forward(self.W, self.S, self.Z, self.M)
        np.add(self.rows_nA, self.A, out=self.idx)
        diff, a, quad = self.diff, self.a, self.quad
        np.subtract(q.reshape(-1)[self.idx], self.y, out=diff)
        np.abs(diff, out=a)
        np.minimum(a, self.delta, out=quad)
        np.multiply(quad, 0.5, out=self.y)  # y is free now
        np.subtract(a, self.y, out=a)
        a *= quad
        loss = float(np.mean(a))
        np.clip(diff, -self.delta, self.delta, out=diff)
        diff /= diff.size
        self.backward(diff)
        self.clip_and_adam()
        return loss

    def fwd_bwd_adam(self, dq: np.ndarray) -> None:
        """Forward with caches, backward from a given dL/dQ, Adam (no clip)."""
        self.forward(self.W, self.S, self.Z, self.M)
        self.D[-1][...] = dq
        self.backward(None)
        self.adam()

    def backward(self, dq_sa) -> None:
        L = len(self.W)
        d = self.D[-1]
        if dq_sa is not None:
            d.fill(0)
            d.reshape(-1)[self.idx] = dq_sa
        for i in range(L - 1, -1, -1):
            x = self.Z[i - 1] if i > 0 else self.S
            gW, gb = self.G[i]
            np.matmul(x.T, d, out=gW)
            np.sum(d, axis=0, out=gb)
            if i > 0:
                np.matmul(d, self.W[i][0].T, out=self.D[i - 1])
                d = self.D[i - 1]
                np.multiply(d, self.M[i - 1], out=d)

    def clip_and_adam(self) -> None:
        g = self.g
        norm = math.sqrt(float(np.vdot(g, g)))
        if norm > self.max_norm:
            g *= self.max_norm / (norm + 1e-12)
        self.adam()

    def adam(self) -> None:
        self.t += 1
        b1, b2, g, m, v, tmp = self.b1, self.b2, self.g, self.m, self.v, self.tmp
        c2 = float(np.sqrt(1.0 - b2**self.t))
        step, eps = self.lr * c2 / (1.0 - b1**self.t), self.eps * c2
        np.subtract(g, m, out=tmp)
        tmp *= 1.0 - b1
        m += tmp
        np.multiply(g, g, out=tmp)
        tmp -= v
        tmp *= 1.0 - b2
        v += tmp
        np.sqrt(v, out=tmp)
        tmp += eps
        np.divide(m, tmp, out=tmp)
        tmp *= step
        self.flat -= tmp

    def full_step(self) -> float:
        self.sample()
        self.target()
        return self.fit()


def rlbook_step(agent: DQNAgent, buffer: ReplayBuffer, gamma: float) -> float:
    """One update exactly as train_dqn makes it."""
    b = buffer.sample(agent.config.batch_size)
    q_next = agent.next_q(b.next_obs)
    target = b.reward + gamma * (1.0 - b.terminated) * q_next
    return agent.fit(b.obs, b.action, target)


def _median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


def micro(reps: int, inner: int = 1) -> None:
    """Interleaved medians of the DQN update, rlbook against bare numpy.

    Each update is timed on its own (``inner = 1``): on a shared machine a few
    updates are preempted for milliseconds, which the median of single updates
    leaves out and the mean of a block would not."""
    print(f"before: {calibration_line()}")
    agent, buffer = micro_setup(0)
    bare = BareDQN(agent, buffer, 0)
    gamma = agent.config.gamma
    B = agent.config.batch_size
    dq = np.random.default_rng(5).normal(size=(B, agent.n_actions)) / B
    dq = dq.astype(agent.dtype)
    obs = buffer.obs[:B].copy()
    # a second pair of networks and optimisers for the forward + backward + Adam
    # rows (they train on a fixed batch, apart from the full steps)
    net = agent.q.copy()
    opt = Adam(net.params, lr=agent.config.lr)
    g = np.zeros_like(net.flat)
    # what fit asks for, where the version has it: no dL/dx of the first layer
    skip_dx = "input_grad" in inspect.signature(net.backward).parameters
    kw = {"input_grad": False} if skip_dx else {}
    bare_fba = BareDQN(agent, buffer, 0)
    bare_fba.S[...] = obs
    a = np.random.default_rng(6).standard_normal((64, 64)).astype(np.float32)
    c = np.empty_like(a)

    def t_rlbook():
        for _ in range(inner):
            rlbook_step(agent, buffer, gamma)

    def t_bare():
        for _ in range(inner):
            bare.full_step()

    def t_fba_rlbook():
        for _ in range(inner):
            _, cache = net.forward(obs)
            net.backward(dq, cache, out=g, **kw)
            opt.step(g)

    def t_fba_bare():
        for _ in range(inner):
            bare_fba.fwd_bwd_adam(dq)

    def t_matmul():
        for _ in range(inner):
            np.matmul(a, a, out=c)

    cases = {
        "rlbook full step": t_rlbook,
        "bare full step": t_bare,
        "rlbook forward + backward + Adam": t_fba_rlbook,
        "bare forward + backward + Adam": t_fba_bare,
        "one 64x64 @ 64x64 float32 matmul": t_matmul,
    }
    times = {k: [] for k in cases}
    clock = time.perf_counter
    for r in range(reps):
        order = list(cases.items())
        if r % 2:
            order.reverse()  # neither side always runs first
        for name, fn in order:
            t0 = clock()
            fn()
            times[name].append((clock() - t0) / inner)
    same = np.array_equal(agent.q.flat, bare.flat) and np.array_equal(
        net.flat, bare_fba.flat
    )
    med = {k: _median_us(v) for k, v in times.items()}
    print(
        f"one DQN update (64x64 ReLU, batch {B}, float32, Double-DQN, Huber, clip, "
        f"Adam), median of {reps} x {inner}, interleaved, calls timed one by one"
    )
    print(f"{'':36} {'us':>8}")
    for k, v in med.items():
        print(f"{k:36} {v:8.1f}")
    full = med["rlbook full step"] / med["bare full step"]
    part = (
        med["rlbook forward + backward + Adam"] / med["bare forward + backward + Adam"]
    )
    print(f"full step, rlbook / bare: {full:.2f}x")
    print(f"forward + backward + Adam, rlbook / bare: {part:.2f}x")
    print(f"rlbook backward skips the first layer's dL/dx: {skip_dx}")
    print(f"after {reps * inner} updates rlbook and bare weights bit-identical: {same}")
    print(f"after: {calibration_line()}")


# --------------------------------------------------------------------------- against


def one_run(seed: int) -> dict:
    """train_dqn(DQNConfig()) on one seed: wall time and a digest of the result."""
    start, cpu = time.perf_counter(), time.process_time()
    run = train_dqn(gym.make("CartPole-v1"), DQNConfig(), seed=seed)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    h, agent = run.history, run.agent
    digest = hashlib.sha256(h.to_numpy(dtype=float).tobytes())
    for a in (
        agent.q.flat,
        agent.q_target.flat,
        agent.optimizer._m,
        agent.optimizer._v,
    ):
        digest.update(a.tobytes())
    attrs = {k: v for k, v in h.attrs.items() if k != "wall_s"}
    digest.update(repr(sorted(attrs.items())).encode())
    steps = int(h.attrs["env_steps"])
    return dict(wall=wall, cpu=cpu, steps=steps, digest=digest.hexdigest())


def _run_in(checkout: Path, seed: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--one", str(seed)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def against(other: Path, seeds: list[int]) -> None:
    """Wall time per seed, this checkout against ``other``, interleaved."""
    here = Path(__file__).resolve().parent.parent
    if not (other / "rlbook" / "__init__.py").is_file():
        raise SystemExit(f"--against: {other} holds no rlbook package")
    print(f"before: {calibration_line()}")
    rows = []
    for i, seed in enumerate(seeds):
        pair = [("other", other), ("this", here)]
        order = pair if i % 2 == 0 else pair[::-1]  # neither always first
        res = {name: _run_in(path, seed) for name, path in order}
        rows.append((seed, res["other"], res["this"]))
    print("\ntrain_dqn(DQNConfig()) on CartPole-v1, s per seed (subprocesses)")
    print(
        f"{'seed':>4} {'wall other':>10} {'wall this':>9} {'ratio':>5} "
        f"{'cpu other':>9} {'cpu this':>8} {'ratio':>5} {'env steps':>9} identical"
    )
    for seed, a, b in rows:
        same = a["digest"] == b["digest"] and a["steps"] == b["steps"]
        wall, cpu = b["wall"] / a["wall"], b["cpu"] / a["cpu"]
        print(
            f"{seed:>4} {a['wall']:10.1f} {b['wall']:9.1f} {wall:5.2f} "
            f"{a['cpu']:9.1f} {b['cpu']:8.1f} {cpu:5.2f} {b['steps']:9d} {same}"
        )
    for key in ("wall", "cpu"):
        total = sum(b[key] for *_, b in rows) / sum(a[key] for _, a, _ in rows)
        print(f"total {key} time, this / other: {total:.2f}")
    print(f"after: {calibration_line()}")


if __name__ == "__main__":
    main()
