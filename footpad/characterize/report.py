"""The report of a characterization: ``report.md``, PNG figures (matplotlib Agg), ``identified.toml``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from footpad.characterize.common import axis_index, linear
from footpad.characterize.run import CharacterizeResult, fmt_ci


def _units(axis: str) -> tuple[str, str, str]:
    """(effort, damping, velocity) units of a joint."""
    return ("N", "N s/m", "m/s") if linear(axis_index(axis)) else ("Nm", "Nm s/rad", "rad/s")


def write_report(result: CharacterizeResult, out: str | Path, figures: bool = True) -> Path:
    """Write ``report.md``, the figures and ``identified.toml`` into ``out``; returns the report's path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = result.identified()
    model.save(out / "identified.toml")
    figs = _figures(result, out) if figures else {}
    r = result
    lines = [f"# Characterization of `{r.url}`", "",
             f"{r.date}; tests: {', '.join(r.tests)}; {r.sim_time:.1f} s of platform time in {r.wall_time:.1f} s wall.",
             ""]
    if r.interrupted:
        lines += [f"**Stopped early: {r.interrupted}.** What was measured before is below.", ""]
    for s in r.skipped:
        lines += [f"*Skipped: {s}.*", ""]
    lines += ["## Safety limits of the run", "", "```toml", "[safety]"]
    lines += [f"{k} = {v}" for k, v in r.safety.items()]
    lines += ["```", ""]
    if r.friction:
        lines += ["## Friction", "",
                  "Constant-velocity sweeps in both directions; fit `F = F_c sgn(v) + b v + c0` "
                  "(+ Stribeck `(F_c + F_s exp(-(v/v_s)^2)) sgn(v)` if an F-test at 5 % resolves it). "
                  "95 % intervals in brackets.", "",
                  "| axis | Coulomb F_c | viscous b | offset c0 | Stribeck | residual std | window |",
                  "|---|---|---|---|---|---|---|"]
        for a, f in r.friction.items():
            eu, du, _vu = _units(a)
            t = f.terms
            strib = (f"F_s {fmt_ci(t.stribeck_force, t.stribeck_force_ci)} {eu}, "
                     f"v_s {fmt_ci(t.stribeck_velocity, t.stribeck_velocity_ci)} {_vu}"
                     if t.stribeck_force else "not resolved")
            lines.append(f"| {a} | {fmt_ci(t.coulomb, t.coulomb_ci)} {eu} | {fmt_ci(t.viscous, t.viscous_ci)} {du} | "
                         f"{fmt_ci(f.offset, f.offset_ci)} {eu} | {strib} | {f.sigma:.3g} {eu} | {f.window_time:.2f} s |")
        lines.append("")
        for a, f in r.friction.items():
            for n in f.notes:
                lines.append(f"- {a}: {n}")
        lines.append("")
        if "friction" in figs:
            lines += [f"![friction]({figs['friction']})", ""]
    grav = {a: f.gravity for a, f in r.friction.items() if f.gravity is not None}
    if r.inertia or grav:
        lines += ["## Inertia and gravity against the model", "",
                  "Chirp responses; `scale` = identified / model (`mass_matrix(q)` diagonal, `gravity(q)`).", "",
                  "| axis | model M_ii | inertia scale | residual std | samples |", "|---|---|---|---|---|"]
        for a, m in r.inertia.items():
            eu = _units(a)[0]
            mu = "kg" if linear(axis_index(a)) else "kg m^2"
            lines.append(f"| {a} | {m.model_inertia:.4g} {mu} | {fmt_ci(m.scale.scale, m.scale.scale_ci)} | "
                         f"{m.sigma:.3g} {eu} | {m.n} |")
        lines.append("")
        for a, g in grav.items():
            lines.append(f"- gravity {a}: scale {fmt_ci(g.scale, g.scale_ci)} (mean of both sweep directions of the "
                         "slowest speed vs `gravity(q)`)")
        lines.append("")
        if "inertia" in figs:
            lines += [f"![inertia]({figs['inertia']})", ""]
    if r.zwidth:
        lines += ["## Z-width", "",
                  "Virtual wall `-K e - B de/dt` (backward difference, zero-order hold at period T) held in contact; "
                  "K_max = largest stable K of the bounded search; references: Colgate-Schenkel passivity "
                  "`K < 2 (b - |B|) / T` and the exact stability bound of the sampled loop with the axis' mass.", "",
                  "| axis | T [ms] | B | b | K_max | first unstable K | K cap (ratings) | Colgate | discrete loop | "
                  "K_max / discrete | trials |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for z in r.zwidth:
            ku = "N/m" if linear(axis_index(z.axis)) else "Nm/rad"
            unst = f"{z.K_unstable:.4g}" if z.K_unstable is not None else "none (<= cap)"
            ratio = z.K_max / z.discrete if z.discrete > 0 else float("nan")
            lines.append(f"| {z.axis} | {z.period * 1e3:g} | {z.B:.3g} | {z.b:.3g} | {z.K_max:.4g} {ku} | {unst} | "
                         f"{z.K_cap:.4g} | {z.colgate:.4g} | {z.discrete:.4g} | {ratio:.2f} | {len(z.trials)} |")
        lines.append("")
        if "zwidth" in figs:
            lines += [f"![zwidth]({figs['zwidth']})", ""]
    if r.transparency:
        lines += ["## Transparency", "",
                  "Desired vs F/T-measured foot force under the foot model (`tau = g + J^T F_d`).", "",
                  "| axis | task-profile RMSE raw | RMSE, both 10 Hz low-passed | lag | |H| at the tones | phase [deg] |",
                  "|---|---|---|---|---|---|"]
        for a, tr in r.transparency.items():
            mags = ", ".join(f"{f:g} Hz: {m:.2f}" for f, m in zip(tr.freqs, tr.magnitude))
            ph = ", ".join(f"{p:.0f}" for p in tr.phase_deg)
            lines.append(f"| {a} | {tr.rmse_raw:.3f} N | {tr.rmse_filtered:.3f} N | {tr.lag * 1e3:.0f} ms | {mags} | {ph} |")
        lines.append("")
        if "transparency" in figs:
            lines += [f"![transparency]({figs['transparency']})", ""]
    lines += ["## identified.toml", "", "```toml", model.to_toml().rstrip(), "```", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _figures(r: CharacterizeResult, out: Path) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, str] = {}
    if r.friction:
        fig, axes = plt.subplots(1, len(r.friction), figsize=(4 * len(r.friction), 3.4), squeeze=False)
        for ax, (a, f) in zip(axes[0], r.friction.items()):
            eu, _du, vu = _units(a)
            v = np.array([p.velocity for p in f.points])
            F = np.array([p.effort for p in f.points])
            ax.plot(v, F, "o", label="windows")
            vv = np.linspace(v.min(), v.max(), 200)
            t = f.terms
            model = np.sign(vv) * (t.coulomb + (t.stribeck_force * np.exp(-(vv / t.stribeck_velocity) ** 2)
                                                if t.stribeck_force else 0.0)) + t.viscous * vv + f.offset
            ax.plot(vv, model, "-", label="fit")
            ax.set_xlabel(f"{a} velocity [{vu}]")
            ax.set_ylabel(f"effort - g(q) [{eu}]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "friction.png", dpi=100)
        plt.close(fig)
        figs["friction"] = "friction.png"
    if r.inertia:
        fig, axes = plt.subplots(1, len(r.inertia), figsize=(4 * len(r.inertia), 3.4), squeeze=False)
        for ax, (a, m) in zip(axes[0], r.inertia.items()):
            eu = _units(a)[0]
            ax.plot(m.predicted, m.measured, ".", ms=2)
            lim = [float(np.min(m.predicted)), float(np.max(m.predicted))]
            ax.plot(lim, lim, "k-", lw=0.8)
            ax.set_xlabel(f"fit s (M q_ddot)_{a} + c [{eu}]")
            ax.set_ylabel(f"tau - g - friction [{eu}]")
            ax.set_title(f"{a}: scale {m.scale.scale:.3f}", fontsize=9)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "inertia.png", dpi=100)
        plt.close(fig)
        figs["inertia"] = "inertia.png"
    if r.zwidth:
        keys = sorted({(z.axis, z.period) for z in r.zwidth}, key=lambda k: (k[0], k[1]))
        fig, axes = plt.subplots(1, len(keys), figsize=(3.6 * len(keys), 3.4), squeeze=False)
        for ax, (a, T) in zip(axes[0], keys):
            lines = [z for z in r.zwidth if z.axis == a and z.period == T]
            for z in lines:
                for tr in z.trials:
                    ax.plot(tr.B, tr.K, "o" if tr.stable else "x", color="tab:green" if tr.stable else "tab:red", ms=4)
            B = np.array([z.B for z in lines])
            ax.plot(B, [z.K_max for z in lines], "g-", label="K_max (search)")
            ax.plot(B, [z.discrete for z in lines], "k--", label="discrete loop")
            ax.plot(B, [z.colgate for z in lines], "b:", label="Colgate passivity")
            ax.axhline(lines[0].K_cap, color="0.6", lw=0.8, label="ratings cap")
            ax.set_title(f"{a}, T = {T * 1e3:g} ms", fontsize=9)
            ax.set_xlabel("B")
            ax.set_ylabel("K")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "zwidth.png", dpi=100)
        plt.close(fig)
        figs["zwidth"] = "zwidth.png"
    if r.transparency:
        n = len(r.transparency)
        fig, axes = plt.subplots(3, n, figsize=(4.2 * n, 8), squeeze=False)
        for k, (a, tr) in enumerate(r.transparency.items()):
            axes[0, k].semilogx(tr.freqs, 20 * np.log10(tr.magnitude), "o-")
            axes[0, k].set_ylabel("|measured / desired| [dB]")
            axes[0, k].set_title(f"tip {a}", fontsize=9)
            axes[1, k].semilogx(tr.freqs, tr.phase_deg, "o-")
            axes[1, k].set_ylabel("phase [deg]")
            axes[1, k].set_xlabel("frequency [Hz]")
            t, d, m = tr.profile
            axes[2, k].plot(t, d, label="desired")
            axes[2, k].plot(t, m, label="F/T at the foot", lw=0.8)
            axes[2, k].set_xlabel("time [s]")
            axes[2, k].set_ylabel("force [N]")
            axes[2, k].set_title(f"task profile: RMSE {tr.rmse_raw:.2f} N raw, {tr.rmse_filtered:.2f} N at 10 Hz",
                                 fontsize=8)
            axes[2, k].legend(fontsize=7)
            for ax in axes[:, k]:
                ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "transparency.png", dpi=100)
        plt.close(fig)
        figs["transparency"] = "transparency.png"
    return figs


def summary(result: CharacterizeResult) -> str:
    """A short plain-text summary (for the terminal)."""
    out = []
    for a, f in result.friction.items():
        eu, du, _ = _units(a)
        out.append(f"friction {a}: Coulomb {fmt_ci(f.terms.coulomb, f.terms.coulomb_ci)} {eu}, "
                   f"viscous {fmt_ci(f.terms.viscous, f.terms.viscous_ci)} {du}")
    for a, m in result.inertia.items():
        out.append(f"inertia {a}: scale {fmt_ci(m.scale.scale, m.scale.scale_ci)} (model M_ii {m.model_inertia:.4g})")
    for a, f in result.friction.items():
        if f.gravity is not None:
            out.append(f"gravity {a}: scale {fmt_ci(f.gravity.scale, f.gravity.scale_ci)}")
    for z in result.zwidth:
        out.append(f"z-width {z.axis} T={z.period * 1e3:g} ms B={z.B:.3g}: K_max {z.K_max:.4g} "
                   f"(discrete bound {z.discrete:.4g}, Colgate {z.colgate:.4g}, cap {z.K_cap:.4g})")
    for a, t in result.transparency.items():
        m = ", ".join(f"{f:g}Hz {v:.2f}" for f, v in zip(t.freqs, t.magnitude))
        out.append(f"transparency {a}: RMSE {t.rmse_raw:.3f} N raw, {t.rmse_filtered:.3f} N filtered; |H| {m}")
    if result.interrupted:
        out.append(f"stopped early: {result.interrupted}")
    if not math.isfinite(result.wall_time):
        pass
    return "\n".join(out)


__all__ = ["summary", "write_report"]
