"""Named parameter sets: loading, provenance, and what they change in the controller."""

from __future__ import annotations

import numpy as np
import pytest

from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.lexform import BOX, COST_STAGE
from htmpc.paramsets import DEFAULT_PARAMS, available_params, load_params
from htmpc.references import ConstantReference
from htmpc.tasks import EEPositionTask


def test_shipped_sets_load_and_name_their_source():
    assert {"published", "july-2023"} <= set(available_params())
    for name in available_params():
        ps = load_params(name)
        assert ps.name == name == ps.config().params_name
        assert "utiasDSL/mobile_manipulation" in ps.provenance
        assert ps.describe()["source"].endswith(f"{name}.toml")


def test_published_is_the_default_and_equals_the_library_defaults():
    ps = load_params()
    assert ps.name == DEFAULT_PARAMS == "published"
    cfg, lib = ps.config(), HTMPCConfig()
    for field in ("horizon", "dt", "max_iter", "lex_form", "lex_tolerance", "hessian_regularisation", "line_search",
                  "soft"):
        assert getattr(cfg, field) == getattr(lib, field), field
    for name in ("velocity", "acceleration", "jerk"):
        np.testing.assert_array_equal(getattr(cfg.effort, name), getattr(lib.effort, name))
    assert cfg.task_weight_scale("ee") == (1.0, 1.0)


def test_july_2023_weights():
    cfg = load_params("july-2023").config()
    np.testing.assert_allclose(cfg.effort.velocity, 0.01)
    np.testing.assert_allclose(cfg.effort.acceleration, [0.1] * 3 + [0.01] * 6)
    assert cfg.task_weight_scale("ee") == (2.0, 1.0)
    assert cfg.task_weight_scale("base") == (1.0, 1.0)


def test_task_weights_reach_the_qp_parameters():
    ht = HTMPC(load_params("july-2023").config())
    task = EEPositionTask(ConstantReference(np.zeros(3)))
    _, weights = ht.task_parameters(0.0, [task])
    n = ht.config.horizon
    np.testing.assert_allclose(weights[0][: 3 * n] ** 2, 2.0)  # Q 2
    np.testing.assert_allclose(weights[0][3 * n :] ** 2, 10.0)  # P 10
    tuned = EEPositionTask(ConstantReference(np.zeros(3)), stage_weight=10.0, terminal_weight=100.0)
    _, weights = ht.task_parameters(0.0, [tuned])
    np.testing.assert_allclose(weights[0][:3] ** 2, 20.0)  # a task's own weights are scaled alike


def test_a_file_path_and_overrides(tmp_path):
    text = load_params("july-2023").source
    assert text
    path = tmp_path / "mine.toml"
    from importlib import resources

    body = resources.files("htmpc").joinpath("param_sets", "published.toml").read_text()
    path.write_text(body.replace('name = "published"', 'name = "mine"').replace("lex_tolerance = 0.01",
                                                                                "lex_tolerance = 0.002"))
    ps = load_params(path)
    assert ps.name == "mine" and ps.config().lex_tolerance == 0.002 and ps.config().lex_form is BOX
    assert ps.config(lex_form=COST_STAGE).lex_form == COST_STAGE


def test_bad_sets_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="published"):
        load_params("no-such-set")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nprovenance = "y"\n[controller]\nhorizn = 10\n')
    with pytest.raises(ConfigError, match="horizn"):
        load_params(bad)
    bad.write_text('name = "x"\nprovenance = "y"\n[controller]\nlex_form = "cost"\n')
    with pytest.raises(ConfigError, match=r"bad.toml: \[controller\] lex_form must be one of \['box', 'cost_stage'"):
        load_params(bad)
    bad.write_text('name = "x"\n')
    with pytest.raises(ConfigError, match="provenance"):
        load_params(bad)


def test_node_setting_selects_the_set():
    from htmpc.node.config import HTMPCNodeConfig

    cfg = HTMPCNodeConfig(params="july-2023", base_speed_limit_m_s=0.5)
    controller_cfg = cfg.controller_config()
    assert controller_cfg.params_name == "july-2023"
    assert controller_cfg.limits.v_max[0] == pytest.approx(0.5)
    assert HTMPCNodeConfig().controller_config().params_name == "published"
    with pytest.raises(ConfigError):
        HTMPCNodeConfig(params="nope")
