"""Schematic of the H-infinity paper drawn from the code objects: Fig. 2 (notebook ``07_schematics``).

FIGURE 2 of the paper, "Block diagram of NLOS-tolerant localization and reference
tracking control of indoor mobile robot in WSN", is redrawn with matplotlib patches,
arrows and text. Every dimension, order and rule count in the labels is read from the
objects passed in (:class:`~nlos_repro.config.SectionV`, the augmented systems of
:mod:`nlos_repro.augmented` and the :class:`~nlos_repro.tracking.TrackingDesign`), so the
picture follows the code: change ``cfg.d`` and the bias block, the state dimensions and the
observer label change with it.

Every block patch carries ``gid = "block:<name>"`` and every signal arrow
``gid = "arrow:<name>"``; the texts of a block carry ``gid = "text:<name>"``. The tests use
these to check what was drawn.
"""

from __future__ import annotations

from functools import partial

from repro_core import diagrams

__all__ = ["fig2_block_diagram", "fig2_dimensions", "BLOCKS"]

#: Names (gid suffixes) of the blocks of Fig. 2, in drawing order.
BLOCKS = ("reference", "controller", "downlink", "actuator_bias", "robot", "receivers",
          "sensor_bias", "observer")

_COLORS = {"reference": "#e8f1fb", "controller": "#e8f1fb", "observer": "#e8f1fb",
           "downlink": "#fdf0e1", "actuator_bias": "#fbe3e3", "sensor_bias": "#fbe3e3",
           "robot": "#e7f5e7", "receivers": "#e7f5e7"}
_box = partial(diagrams.box, colors=_COLORS, line_fontsize=9.0)
_arrow = partial(diagrams.arrow, head_size=14)


def fig2_dimensions(cfg, filter_sys, tracking_sys):
    """Dimensions shown in Fig. 2, read from the system objects.

    Parameters
    ----------
    cfg : nlos_repro.config.SectionV
    filter_sys : nlos_repro.augmented.FilterSystem
        The localization system (11), ``filter_system(cfg)``.
    tracking_sys : nlos_repro.augmented.TrackingSystem
        The tracking system (26), ``tracking_system(cfg)``.

    Returns
    -------
    dict
        ``J``, ``d``, ``d_f``, ``n_filter`` (dim of X_bar in (11)), ``n_tracking`` (in (26)),
        ``n_pose``, ``n_u``, ``n_z``, ``n_s``, ``n_f`` (dims of one bias sample),
        ``n_S``, ``n_F`` (stacked bias states), ``n_receivers``.

    Raises
    ------
    ValueError
        If the systems were not built from ``cfg`` (orders or rule counts disagree).
    """
    if filter_sys.d is None:
        raise ValueError("filter_sys: needs the smoothing model (8); got a pose-only system")
    if (filter_sys.d, tracking_sys.d, tracking_sys.d_f) != (cfg.d, cfg.d, cfg.d_f):
        raise ValueError(f"systems (d={filter_sys.d}/{tracking_sys.d}, d_f={tracking_sys.d_f}) "
                         f"were not built from cfg (d={cfg.d}, d_f={cfg.d_f})")
    J = filter_sys.C_bar.shape[0]
    if tracking_sys.A_bar.shape[0] != J:
        raise ValueError(f"rule counts differ: filter {J}, tracking {tracking_sys.A_bar.shape[0]}")
    n_S = filter_sys.n_bias
    act = tracking_sys.actuator_slice
    n_F = act.stop - act.start
    return {
        "J": int(J), "d": int(cfg.d), "d_f": int(cfg.d_f),
        "n_filter": int(filter_sys.n_states), "n_tracking": int(tracking_sys.n_states),
        "n_pose": int(filter_sys.n_states - n_S), "n_u": int(tracking_sys.B_bar.shape[2]),
        "n_z": int(filter_sys.C_bar.shape[1]), "n_S": int(n_S), "n_F": int(n_F),
        "n_s": int(n_S // (cfg.d + 1)), "n_f": int(n_F // (cfg.d_f + 1)),
        "n_receivers": len(cfg.receivers),
    }


def fig2_block_diagram(cfg, filter_sys, tracking_sys, design=None, *, ax=None):
    """Draw Fig. 2 of the H-infinity paper from the code objects.

    Parameters
    ----------
    cfg : nlos_repro.config.SectionV
        Orders ``d`` (8) and ``d_f`` (25), the receivers.
    filter_sys : nlos_repro.augmented.FilterSystem
        ``filter_system(cfg)``: X_bar = [S; X] of (11) and J.
    tracking_sys : nlos_repro.augmented.TrackingSystem
        ``tracking_system(cfg)``: X_bar = [F; S; X] of (26).
    design : nlos_repro.tracking.TrackingDesign, optional
        Source of ``A_r = a_r I`` of the reference model (33); default ``TrackingDesign()``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (a new 14 x 8 in figure otherwise).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if design is None:
        from ..tracking import TrackingDesign
        design = TrackingDesign()
    k = fig2_dimensions(cfg, filter_sys, tracking_sys)
    fig, ax = diagrams.canvas(ax, figsize=(14, 8.0), xlim=(0, 17.9), ylim=(-0.3, 9.9), top=0.95)
    R = r"\mathbb{R}"
    Xb, Xh = r"\bar{X}", r"\hat{\bar{X}}"

    # ---- top row: reference model -> controller -> down-link -> robot
    y_top = 6.3
    ref = _box(ax, "reference", (1.75, y_top), 3.1, 1.9, "Reference model (33)",
               [r"$X_r(t+1) = A_r X_r(t) + B_r r(t)$",
                rf"$A_r = {design.a_r:g}\,I_{{{k['n_pose']}}}$, $B_r = I - A_r$",
                rf"$X_r \in {R}^{{{k['n_pose']}}}$"])
    ctrl = _box(ax, "controller", (5.85, y_top), 3.3, 1.9, "Remote controller (32)",
                [rf"$u = \sum_j \alpha_j \bar{{K}}_j\,({Xh} - {Xb}_r)$",
                 rf"$J = {k['J']}$ gains $\bar{{K}}_j$",
                 rf"$u \in {R}^{{{k['n_u']}}}$"])
    down = _box(ax, "downlink", (9.95, y_top), 2.9, 1.9, "Wireless down-link",
                [r"actuator NLOS:", r"$u(t) + f(t)$"])
    robot = _box(ax, "robot", (14.45, y_top), 3.5, 1.9, "Mobile robot (24)",
                 [r"$X(t+1) = X + B(X)(u + f) + v$",
                  rf"$X = (x, y, \theta) \in {R}^{{{k['n_pose']}}}$"])
    abias = _box(ax, "actuator_bias", (9.95, 8.9), 3.9, 1.35,
                 f"Actuator bias model (25), $d_f = {k['d_f']}$",
                 [r"$F(t+1) = A_f F(t) + M_f \tilde{f}(t)$",
                  rf"$f \in {R}^{{{k['n_f']}}}$, $F \in {R}^{{{k['n_F']}}}$"])

    # ---- right column: receivers with the sensor bias and noise
    y_mid = 3.2
    rx = _box(ax, "receivers", (14.45, y_mid), 3.5, 1.9,
              f"{k['n_receivers']} receivers: TDOA + heading",
              [r"$Z(t) = C(X) + n(t) + D\,s(t)$",
               rf"$Z \in {R}^{{{k['n_z']}}}$ ({k['n_receivers'] - 1} TDOA, 1 heading)"])
    sbias = _box(ax, "sensor_bias", (14.45, 0.65), 3.9, 1.35,
                 f"Sensor bias model (8), $d = {k['d']}$",
                 [r"$S(t+1) = A_s S(t) + M_s \tilde{s}(t)$",
                  rf"$s \in {R}^{{{k['n_s']}}}$, $S \in {R}^{{{k['n_S']}}}$"])

    # ---- bottom: the fuzzy observer
    obs = _box(ax, "observer", (6.4, y_mid), 6.6, 2.6,
               r"Fuzzy H$\infty$ NLOS-tolerant observer (15) / (32)",
               [rf"${Xh}(t+1) = \sum_i \alpha_i\,[\bar{{A}}_i {Xh} + \bar{{B}}_i u"
                rf" + \bar{{L}}_i (Z - \hat{{Z}})]$",
                rf"localization (15): ${Xb} = [S;\,X] \in {R}^{{{k['n_filter']}}}$",
                rf"tracking (32): ${Xb} = [F;\,S;\,X] \in {R}^{{{k['n_tracking']}}}$",
                rf"$J = {k['J']}$ rules ($\alpha_i$, $\bar{{L}}_i$)"])

    # ---- signals
    _arrow(ax, "reference", (ref["x1"], y_top), (ctrl["x0"], y_top), rf"${Xb}_r$", dx=0, dy=0.22)
    _arrow(ax, "u", (ctrl["x1"], y_top), (down["x0"], y_top), r"$u(t)$", dx=0, dy=0.22)
    _arrow(ax, "u_plus_f", (down["x1"], y_top), (robot["x0"], y_top), r"$u + f$", dx=0, dy=0.22)
    _arrow(ax, "f", (abias["cx"], abias["y0"]), (down["cx"], down["y1"]), r"$f(t)$", dx=0.45, dy=0)
    _arrow(ax, "v", (robot["cx"], 9.5), (robot["cx"], robot["y1"]),
           rf"$v(t) \in {R}^{{{k['n_pose']}}}$", dx=0.95, dy=0.25)
    _arrow(ax, "X", (robot["cx"], robot["y0"]), (rx["cx"], rx["y1"]), r"$X(t)$", dx=0.45, dy=0)
    _arrow(ax, "s", (sbias["cx"], sbias["y1"]), (rx["cx"], rx["y0"]), r"$s(t)$", dx=0.45, dy=0)
    _arrow(ax, "n", (17.8, y_mid), (rx["x1"], y_mid), "", dx=0, dy=0)
    ax.text(17.05, y_mid + 0.25, rf"$n(t) \in {R}^{{{k['n_z']}}}$", ha="center", va="bottom",
            fontsize=9, gid="label:n")
    _arrow(ax, "Z", (rx["x0"], y_mid), (obs["x1"], y_mid), r"$Z(t)$", dx=0, dy=0.22)
    ax.text((rx["x0"] + obs["x1"]) / 2, y_mid - 0.25, "WSN up-link", ha="center", va="top",
            fontsize=8.5, style="italic", gid="label:uplink")
    # X_hat from the observer up into the controller; u branched down into the observer
    xh_x = ctrl["x0"] + 0.8
    _arrow(ax, "X_hat", (xh_x, obs["y1"]), (xh_x, ctrl["y0"]),
           rf"${Xh} = [\hat{{F}};\,\hat{{S}};\,\hat{{X}}]$", dx=-1.35, dy=0)
    u_x = (ctrl["x1"] + down["x0"]) / 2
    ax.plot([u_x], [y_top], "ko", ms=4, gid="junction:u")
    _arrow(ax, "u_to_observer", (u_x, y_top), (u_x, obs["y1"]), r"$u(t)$", dx=-0.4, dy=-0.3)
    ax.set_title("Fig. 2 (H$\\infty$ paper): NLOS-tolerant localization and reference tracking "
                 "control in a WSN", fontsize=11)
    return fig


# ----------------------------------------------------------------------------- private
