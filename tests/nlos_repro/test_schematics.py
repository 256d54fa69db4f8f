"""The schematic figures are drawn from the code objects (nlos_repro.figures / teleop_sanfis.figures)."""

import dataclasses

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from nlos_repro.augmented import filter_system, tracking_system  # noqa: E402
from nlos_repro.config import SectionV  # noqa: E402
from nlos_repro.figures.schematics import BLOCKS, fig2_block_diagram, fig2_dimensions  # noqa: E402
from teleop_sanfis.anfis import ANFIS  # noqa: E402
from teleop_sanfis.config import TeleopConfig  # noqa: E402
from teleop_sanfis.figures.schematics import (  # noqa: E402
    compensator_input_labels,
    fig1_path_following,
    fig2_control_structure,
    fig3_network,
)


def _gids(fig, prefix):
    return [a.get_gid() for a in fig.findobj() if (a.get_gid() or "").startswith(prefix)]


def _texts(fig):
    return " ".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


@pytest.mark.parametrize("n_inputs, n_mfs", [(3, 2), (2, 3)])
def test_fig3_nodes_and_edges_follow_the_network(n_inputs, n_mfs):
    model = ANFIS(n_inputs=n_inputs, n_mfs=n_mfs)
    fig = fig3_network(model)
    nodes = _gids(fig, "node:")
    assert sum(g.startswith("node:rule:") for g in nodes) == model.n_rules
    assert sum(g.startswith("node:norm:") for g in nodes) == model.n_rules
    assert sum(g.startswith("node:consequent:") for g in nodes) == model.n_rules
    assert sum(g.startswith("node:mf:") for g in nodes) == n_inputs * n_mfs
    assert sum(g.startswith("node:input:") for g in nodes) == n_inputs
    assert nodes.count("node:output") == 1
    mf_rule = set(_gids(fig, "edge:mf-rule:"))
    assert len(mf_rule) == model.n_rules * n_inputs          # one MF per input per rule
    expected = {f"edge:mf-rule:{i}:{m}:{r}" for r, mfs in enumerate(model.rule_mf_indices)
                for i, m in enumerate(mfs)}
    assert mf_rule == expected


def test_fig3_input_labels():
    labels = compensator_input_labels()
    assert len(labels) == TeleopConfig().n_inputs_fuzzy
    fig = fig3_network(ANFIS(n_inputs=3), labels)
    assert all(lab in _texts(fig) for lab in labels)
    assert "$x_{1}$" in _texts(fig3_network(ANFIS(n_inputs=2)))
    with pytest.raises(ValueError):
        fig3_network(ANFIS(n_inputs=3), ["a", "b"])


def _hinf(cfg):
    return fig2_block_diagram(cfg, filter_system(cfg), tracking_system(cfg))


def test_hinf_fig2_labels_follow_the_systems():
    cfg = SectionV()
    fs, ts = filter_system(cfg), tracking_system(cfg)
    fig = fig2_block_diagram(cfg, fs, ts)
    assert set(_gids(fig, "block:")) == {f"block:{b}" for b in BLOCKS}
    text = _texts(fig)
    assert rf"\in \mathbb{{R}}^{{{fs.n_states}}}" in text
    assert rf"\in \mathbb{{R}}^{{{ts.n_states}}}" in text
    assert f"J = {fs.C_bar.shape[0]}$ rules" in text
    assert f"d = {cfg.d}" in text

    cfg1 = dataclasses.replace(cfg, d=1, a_paper=(0.6, 0.4))
    k0, k1 = fig2_dimensions(cfg, fs, ts), fig2_dimensions(cfg1, filter_system(cfg1), tracking_system(cfg1))
    assert k1["n_filter"] == k0["n_filter"] - 3 * (cfg.d - 1)
    text1 = _texts(_hinf(cfg1))
    assert text1 != text
    assert rf"\in \mathbb{{R}}^{{{k1['n_filter']}}}" in text1 and "d = 1" in text1
    with pytest.raises(ValueError):
        fig2_block_diagram(cfg1, fs, ts)                         # systems not built from cfg1


def test_teleop_fig1_fig2_use_the_config():
    cfg = dataclasses.replace(TeleopConfig(), gamma=120.0, n_mfs=3)
    text = _texts(fig2_control_structure(cfg))
    assert r"\Gamma = 120" in text and "27 rules" in text
    assert "K_f = 1" in text
    fig = fig1_path_following(cfg)
    assert {"robot:wheel:right", "robot:wheel:left", "robot:caster", "angle:theta",
            "line:lateral_error"} <= set(_gids(fig, ""))
