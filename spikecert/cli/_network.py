"""``spikecert certify`` and ``spikecert simulate`` of a network spec: the compositional
certificate (THEORY 10.2, 10.10) with the monolithic route beside it for small networks,
and the network simulated as one loop against both.

The other commands refuse a network spec (the loader's error, exit 2), and so do the
options of ``certify`` and ``simulate`` that are about a single loop.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from . import EXIT_FAIL, EXIT_OK
from ._common import banner, human_stream, refuse_options, write_json

__all__ = ["certify_network_spec", "render_network", "render_network_run", "simulate_network_spec"]

#: The horizon of ``simulate`` on a network spec without --horizon (seconds).
NETWORK_HORIZON = 10.0


def certify_network_spec(args: argparse.Namespace, data: Any) -> int:
    """Certify the network spec ``data`` (read from ``args.spec``), print and write it."""
    from ..certify.network import certify_network
    from ..spec.network import network_from_data

    refuse_options([("--delta", args.delta), ("--mat", args.mat), ("--attained", args.attained),
                    ("--verify", args.verify)],
                   "is not supported for networks yet",
                   "spikecert certify NETWORK.toml [--json PATH] [--quiet] (the thresholds are each link group's "
                   "encoder.threshold)")
    net = network_from_data(data, args.spec)
    cert = certify_network(net)
    write_json(args.json, cert.to_dict())
    if not args.quiet and args.json != "-":
        out = human_stream(args.json)
        print(banner("certify", args.spec), file=out)
        render_network(cert, out)
    return EXIT_OK if cert.passed else EXIT_FAIL


def simulate_network_spec(args: argparse.Namespace, data: Any) -> int:
    """Certify the network spec ``data`` and simulate it as one loop (spikecert.simulate.network);
    exit 1 when a certified all-time bound is beaten, or when no certificate gave bounds."""
    from ..certify.network import certify_network
    from ..simulate import SimulationOptions
    from ..simulate.network import simulate_network
    from ..spec.network import network_from_data
    from ._common import check_output, max_work, warm_kernels

    refuse_options([("--delta", args.delta), ("--mat", args.mat), ("--replay", args.replay),
                    ("--max-ics", args.max_ics), ("--workers", args.workers), ("--certificate", args.certificate),
                    ("--continuous" if args.continuous else "--no-continuous", args.continuous is not None)],
                   "is not supported for networks yet",
                   "spikecert simulate NETWORK.toml [--horizon T] [--json PATH] [--quiet] (one run from the "
                   "agents' x0 and the links' initial potentials)")
    check_output(args.json, "--json")
    net = network_from_data(data, args.spec)
    cert = certify_network(net)
    warm_kernels(args.quiet, "simulate")
    horizon = NETWORK_HORIZON if args.horizon is None else args.horizon
    run = simulate_network(net, cert, horizon=horizon, options=SimulationOptions(max_work=max_work(args)))
    write_json(args.json, run.to_dict())
    if not args.quiet and args.json != "-":
        out = human_stream(args.json)
        print(banner("simulate", args.spec), file=out)
        render_network_run(run, out)
    for v in run.violations:
        where = f"agent {v.where} state {v.index[0]}" if v.what != "dwell_time" else f"link {v.where} neuron {v.index}"
        print(f"spikecert simulate: {v.route} {v.what.replace('_', ' ')} bound beaten: {where}: measured "
              f"{v.measured:.6g} against {v.bound:.6g}", file=sys.stderr)
    if not run.bounded:
        print("spikecert simulate: the network is certified by neither route: there is no bound to validate",
              file=sys.stderr)
    elif run.stopped is not None:
        print(f"spikecert simulate: the run stopped early: {run.stopped}", file=sys.stderr)
    return EXIT_OK if run.sound else EXIT_FAIL


def render_network_run(run, file=None) -> None:
    """Print a network run: per agent the measured sups against the bounds (the agents
    nearest their compositional bound first, ten at most), per link the spikes and the
    least inter-spike time against the dwell times, and the verdict."""
    from rich.console import Console
    from rich.table import Table

    console = Console(file=file or sys.stdout, width=150)
    c, m = run.certificate, run.certificate.monolithic
    mono = m is not None and m.state_bound is not None
    n = len(run.state_sup)
    ref = c.state_bound if c.state_bound is not None else (m.state_bound if mono else None)
    score = [float(np.max(run.state_sup[k] / ref[k])) if ref is not None else float(run.state_sup[k].max())
             for k in range(n)]
    order = np.argsort(-np.array(score), kind="stable")[:10]
    t = Table(title=f"Measured |x_p| per agent over [0, {run.horizon:g}] s and the late window "
                    f"[{run.window[0]:g}, {run.window[1]:g}] s, the {len(order)} nearest their bound of {n} agents")
    cols = ["agent", "sup |x_p|", "bound (compositional)", "late sup", "limsup bound (compositional)"]
    if mono:
        cols += ["bound (monolithic)", "limsup bound (monolithic)"]
    for col in cols:
        t.add_column(col, justify="right")
    for k in order:
        row = [str(k), _vec(run.state_sup[k]), "-" if c.state_bound is None else _vec(c.state_bound[k]),
               _vec(run.state_late[k]), "-" if c.state_limsup is None else _vec(c.state_limsup[k])]
        if mono:
            row += [_vec(m.state_bound[k]), _vec(m.limsup[k])]
        t.add_row(*row)
    console.print(t)
    total = int(sum(int(s.sum()) for s in run.spikes))
    gap = min(float(g.min()) for g in run.min_interspike)
    line = f"{total} spikes on {len(run.spikes)} links; least inter-spike time {gap:.4g} s"
    dwell = [(f"{route} dwell time from t = 0", d) for route, d in
             (("compositional", c.dwell_time), ("the loop certificate's", None if m is None else m.loop_dwell_time))
             if d is not None]
    if dwell:
        line += " (" + ", ".join(f"{what}: {min(float(x.min()) for x in d):.4g} s" for what, d in dwell) + ")"
    console.print(line + f"; simulator CPU {run.cpu_s:.2f} s, {run.n_steps} steps", markup=False, soft_wrap=True)
    if run.disagreement is not None:
        bounds = [(route, b) for route, b in (("compositional", c.disagreement),
                                              ("monolithic", None if m is None else m.disagreement)) if b is not None]
        console.print(f"disagreement |x_p,k - x_p,mean| measured {_vec(_largest(run.disagreement))}"
                      + "".join(f", {route} bound {_vec(_largest(b))}" for route, b in bounds)
                      + " (the largest over the agents)", markup=False, soft_wrap=True)
    if run.stopped is not None:
        console.print(f"stopped early: {run.stopped}", markup=False)
    if not run.bounded:
        console.print("[bold red]NO BOUNDS[/]  certified by neither route: nothing to validate")
    elif run.sound:
        routes = [r for r, given in (("compositional", c.state_bound is not None), ("monolithic", mono)) if given]
        console.print("[bold green]SOUND[/]  no certified all-time bound beaten (state sup, disagreement and "
                      "dwell time from t = 0; " + " and ".join(routes) + ")")
    elif run.violations:
        console.print(f"[bold red]UNSOUND[/]  {len(run.violations)} certified bound(s) beaten")
    else:
        console.print("[bold red]UNSOUND[/]  the run stopped before the horizon: a certified network never trips the "
                      "Zeno guard")


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def render_network(cert, file=None) -> None:
    """Print the network certificate: its checks, then per agent its bounds (the
    largest few agents when there are many) and the least dwell times."""
    from rich.console import Console
    from rich.table import Table

    console = Console(file=file or sys.stdout, width=150)
    style = {"pass": "green", "fail": "bold red"}
    table = Table(title=f"spikecert network certificate (compositional, THEORY 10.2): {cert.name}")
    for col in ("check", "status", "margin", "detail"):
        table.add_column(col, overflow="fold")
    for c in cert.checks:
        table.add_row(c.id, f"[{style[c.status]}]{c.status}[/]", _num(c.margin), c.detail)
    console.print(table)
    mono = cert.monolithic
    if cert.state_bound is not None:
        peak = np.array([float(b.max(initial=0.0)) for b in cert.state_bound])
        order = np.argsort(-peak, kind="stable")[:10]
        side = mono is not None and mono.state_bound is not None
        bt = Table(title=f"Bounds on each plant state, the {len(order)} largest of {cert.n_agents} agents "
                         "(all t >= 0 from the spec's X(0) and potentials; limsup)"
                         + ("; monolithic: the network as one loop (THEORY 10.1)" if side else ""))
        cols = ["agent", "sup |x_p| (all t)", "limsup |x_p|"]
        if side:
            cols += ["monolithic sup", "monolithic limsup", "compositional / monolithic (limsup)"]
        for col in cols:
            bt.add_column(col, justify="right")
        for k in order:
            row = [str(k), _vec(cert.state_bound[k]), _vec(cert.state_limsup[k])]
            if side:
                row += [_vec(mono.state_bound[k]), _vec(mono.limsup[k]), _vec(cert.state_limsup[k] / mono.limsup[k])]
            bt.add_row(*row)
        console.print(bt)
        d0 = min(float(d.min()) for d in cert.dwell_time)
        dl = min(float(d.min()) for d in cert.dwell_time_limsup)
        if cert.disagreement is not None:
            line = (f"disagreement |x_p,k - x_p,mean| (THEORY 10.6): compositional {_vec(_largest(cert.disagreement))} "
                    f"(limsup {_vec(_largest(cert.disagreement_limsup))})")
            if mono is not None and mono.disagreement is not None:
                line += (f", monolithic {_vec(_largest(mono.disagreement))} (limsup "
                         f"{_vec(_largest(mono.disagreement_limsup))})")
            console.print(line + ", the largest over the agents", markup=False, soft_wrap=True)
        console.print(f"least dwell time over every link's neurons: {d0:.4g} s from t = 0, {dl:.4g} s in the limsup "
                      f"(signal bounds: max {float(cert.signal_bound.max()):.4g}, limsup "
                      f"{float(cert.signal_limsup.max()):.4g})", markup=False)
    if mono is not None:
        what = (f"A Hurwitz, margin {mono.hurwitz_margin:.4g}" if mono.state_bound is not None else
                f"A not Hurwitz (margin {mono.hurwitz_margin:.4g}): no monolithic bound")
        console.print(f"monolithic route (the network as one loop, THEORY 10.1): {what}", markup=False)
        if mono.link_share is not None and mono.state_limsup is not None:
            _render_link_share(mono, console)
        if mono.certificate is not None:
            _render_loop_certificate(mono, console)
        if mono.state_bound is not None and cert.state_bound is None:
            worst = max(range(cert.n_agents), key=lambda k: float(mono.state_limsup[k].max()))
            console.print(f"  monolithic bounds (the compositional certificate failed): largest at agent {worst}: "
                          f"sup {_vec(mono.state_bound[worst])}, limsup {_vec(mono.state_limsup[worst])} "
                          "(all agents in the JSON)", markup=False)
    if cert.state_bound is not None:
        console.print(f"[bold green]CERTIFIED (compositional)[/]   ({cert.wall_time_s:.2f} s)")
    else:
        failed = ", ".join(c.id for c in cert.checks if c.status != "pass")
        console.print(f"[bold red]NOT CERTIFIED (compositional)[/]  failed: {failed}: no compositional bounds   "
                      f"({cert.wall_time_s:.2f} s)")


def _render_link_share(mono, console) -> None:
    """For the agent with the largest monolithic limsup: the three links with the largest
    share of its spike part (THEORY 10.11: whose thresholds to shrink first)."""
    k = max(range(len(mono.state_limsup)), key=lambda a: float(mono.state_limsup[a].max()))
    i = int(np.argmax(mono.state_limsup[k]))
    share = mono.link_share[k][i]
    top = np.argsort(-share, kind="stable")[:3]
    console.print(f"  largest monolithic limsup at agent {k} (state {i}): {float(mono.state_limsup[k][i]):.4g}, of "
                  f"which spikes {float(share.sum()):.4g}; the links' shares: "
                  + ", ".join(f"link {int(j)} {float(share[j]):.4g}" for j in top) + " (every share in the JSON)",
                  markup=False, soft_wrap=True)


def _render_loop_certificate(mono, console) -> None:
    """The single-loop certificate of the stacked loop: its verdict, the checks it
    failed, its least dwell time from t = 0 (the limsup is in the table above)."""
    lc = mono.certificate
    failed = [c.id for c in lc.failed()]
    line = f"  the stacked loop's single-loop certificate (every check and bound route): {lc.verdict_text}"
    if failed:
        line += " (failed: " + ", ".join(failed) + ")"
    if mono.loop_dwell_time is not None:
        line += f"; least dwell time from t = 0: {min(float(d.min()) for d in mono.loop_dwell_time):.4g} s"
    console.print(line, markup=False)


def _largest(per_agent) -> np.ndarray:
    """The largest over the agents, per plant state."""
    return np.max(np.array([np.asarray(v, float) for v in per_agent]), axis=0)


def _vec(v) -> str:
    return " ".join(_num(float(x)) for x in np.atleast_1d(v))
