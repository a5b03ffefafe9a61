"""Drawing kinematics (`measure.kinematics.analyze`): the Fig. 2A/2B analogues, written beside the
result's files (`measure.kinematics.files`)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bedarmor.measure.kinematics.files import write_kinematics_files


def figure_msd(msd, path, z_c_depth=None):
    """Fig. 2B analogue: MSD(dt) per depth (colour), with ballistic (dt^2) and diffusive (dt) guides."""
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    depth_mm = msd["depth"].values * 1e3
    colours = plt.cm.viridis((depth_mm - depth_mm.min()) / max(np.ptp(depth_mm), 1e-12))
    lag = msd["lag"].values
    for colour, curve in zip(colours, msd["msd"].values * 1e6):
        ax.loglog(lag, curve, color=colour, lw=1.2)
    finite = msd["msd"].values[np.isfinite(msd["msd"].values)] * 1e6
    if finite.size:
        anchor = np.nanmax(finite)
        ax.loglog(lag, anchor * (lag / lag[-1]) ** 2, "r--", lw=1, label=r"advective $\propto \Delta t^2$")
        ax.loglog(lag, np.nanmin(finite) * (lag / lag[0]), "r:", lw=1, label=r"diffusive $\propto \Delta t$")
        ax.set_ylim(np.nanmin(finite) / 3, anchor * 3)
    mappable = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(depth_mm.min(), depth_mm.max()))
    fig.colorbar(
        mappable,
        ax=ax,
        label="depth below surface [mm]" if msd["depth"].attrs.get("reference") == "z_s - z" else "z [mm]",
    )
    if z_c_depth is not None:
        ax.set_title(f"bed load / creep boundary at depth {z_c_depth * 1e3:.1f} mm", fontsize=9)
    ax.set_xlabel(r"$\Delta t$ [s]")
    ax.set_ylabel(r"MSD$_z$ [mm$^2$]")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def figure_profiles(profiles, fit, z_s, path):
    """Fig. 2A analogue: u_z,l and u_z,s against z, and (inset panel) u_x on a log scale with the fit."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(8, 4.2), sharey=True)
    z_mm = profiles.index.to_numpy() * 1e3
    for name, colour, label in (("u_z_l", "C3", "large"), ("u_z_s", "C0", "small")):
        left.errorbar(
            profiles[name] * 1e3,
            z_mm,
            xerr=profiles[f"{name}_se"] * 1e3,
            fmt="o-",
            ms=3,
            color=colour,
            label=label,
        )
    left.axvline(0, color="k", lw=0.5)
    left.set_xlabel(r"$u_z$ [mm/s]")
    left.set_ylabel("z [mm]")
    left.legend(fontsize=8)
    positive = profiles["u_x"] > 0
    right.semilogx(profiles["u_x"][positive] * 1e3, z_mm[positive], "ko", ms=3, label=r"$u_x$ (all grains)")
    if fit is not None:
        z = np.linspace(fit.z_c if not np.isfinite(fit.gamma) else z_mm.min() / 1e3, z_s, 200)
        state = "" if fit.accepted else " (failed: two zones not found)"
        right.semilogx(
            fit.velocity(z) * 1e3,
            z * 1e3,
            "r-" if fit.accepted else "r:",
            label=rf"{fit.form}: $\beta H$ = {fit.beta_hat:.3g}{state}",
        )
        for ax in (left, right):
            ax.axhline(fit.z_c * 1e3, color="grey", ls=":", lw=1)
    for ax in (left, right):
        ax.axhline(z_s * 1e3, color="grey", ls="--", lw=1)
    right.set_xlabel(r"$u_x$ [mm/s]")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_kinematics(result, out_dir):
    """Write a KinematicsResult (`measure.kinematics.write_kinematics_files`) and the Fig. 2A/2B
    analogues beside it (profiles.png, msd.png); return the folder."""
    out = write_kinematics_files(result, out_dir)
    fit = result.fit
    figure_msd(result.msd, out / "msd.png", result.z_s - fit.z_c if result.accepted_fit else None)
    figure_profiles(result.profiles, fit, result.z_s, out / "profiles.png")
    return out
