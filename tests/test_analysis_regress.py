import numpy as np
import pandas as pd
import pytest

from modgait.analysis.regression import GROUPS, regress_load, write_csv
from modgait.gait.params import variable_names


def _design(n, n_legs=4, seed=0):
    rng = np.random.default_rng(seed)
    names = variable_names(n_legs)
    x = np.column_stack([rng.uniform(0.05, 0.30, (n, n_legs)), rng.uniform(0.01, 0.15, (n, n_legs)),
                         rng.uniform(0.10, 0.50, n), rng.uniform(0.51, 0.70, n)])
    return pd.DataFrame(x, columns=names), rng


def test_recovers_known_linear_model():
    df, rng = _design(400)
    true = {"beta": 1.5, "H": 0.4, "L1": 0.8, "V2": -3.0}
    sigma = 0.02
    y = 0.7 + sum(c * df[k] for k, c in true.items()) + rng.normal(0, sigma, len(df))
    df["load"] = y
    res = regress_load(df)
    t = res.table.set_index("variable")
    assert res.n == 400 and res.k == 10
    for k, c in true.items():
        assert abs(t.loc[k, "B"] - c) < 4 * t.loc[k, "se"], k
        assert t.loc[k, "p"] < 1e-6, k
        # standardised coefficient = B * sd(x) / sd(y)
        assert t.loc[k, "beta_std"] == pytest.approx(t.loc[k, "B"] * df[k].std() / df["load"].std())
    nulls = [v for v in t.index if v not in true]
    assert (t.loc[nulls, "p"] > 0.001).all()
    assert abs(res.intercept - 0.7) < 0.05
    assert res.r2 > 0.95 and res.adj_r2 <= res.r2
    assert set(res.significant()) >= set(true)
    assert list(res.groups["group"]) == list(GROUPS)
    assert (res.groups["p"] < 1e-6).all()  # each group holds a real effect
    assert not res.warnings
    # statsmodels' own numbers
    import statsmodels.api as sm

    cols = ["beta", "H"] + [f"L{i}" for i in range(1, 5)] + [f"V{i}" for i in range(1, 5)]
    ref = sm.OLS(df["load"], sm.add_constant(df[cols])).fit()
    assert np.allclose(t.loc[cols, "B"], ref.params[cols])
    assert np.allclose(t.loc[cols, "p"], ref.pvalues[cols])


def test_group_order_and_csv(tmp_path):
    df, rng = _design(60, n_legs=6, seed=1)
    df["load"] = 1 + df["H"] + rng.normal(0, 0.1, 60)
    res = regress_load(df)
    assert list(res.table["variable"][:2]) == ["beta", "H"]
    assert list(res.table["group"].unique()) == list(GROUPS)
    write_csv(res, tmp_path / "r.csv")
    back = pd.read_csv(tmp_path / "r.csv")
    assert set(back["kind"]) == {"coef", "group", "model"}
    assert (back["kind"] == "coef").sum() == 14
    d = res.to_dict()
    assert d["n"] == 60 and len(d["coefficients"]) == 14


def test_small_sample_warning():
    df, rng = _design(20)
    df["load"] = rng.normal(size=20)
    res = regress_load(df)
    assert any("small sample" in w for w in res.warnings)


def test_no_residual_dof():
    df, rng = _design(10)
    df["load"] = rng.normal(size=10)
    res = regress_load(df)
    assert any("no residual degrees of freedom" in w for w in res.warnings)


def test_collinear_warning_and_constant_dropped():
    df, rng = _design(200)
    df["L2"] = df["L1"] * 1.01 + rng.normal(0, 1e-4, 200)  # near-duplicate
    df["V4"] = 0.1  # pinned at a value
    df["load"] = df["H"] + rng.normal(0, 0.1, 200)
    res = regress_load(df)
    msgs = " | ".join(res.warnings)
    assert "collinear" in msgs and "variance inflation" in msgs and "L1" in msgs
    assert "constant over the sample, dropped: V4" in msgs
    assert "V4" not in set(res.table["variable"])


def test_covariates_enter_as_their_own_group():
    """A recorded metric (the stance slip) as an extra regressor: its effect is found, the paper's groups stay."""
    from modgait.analysis.regression import COVARIATES
    from modgait.core.errors import UserError

    df, rng = _design(300)
    df["stance_slip_m_s"] = rng.uniform(0.002, 0.02, len(df))
    df["load"] = 1.0 + 0.4 * df["H"] + 30.0 * df["stance_slip_m_s"] + rng.normal(0, 0.01, len(df))
    res = regress_load(df, covariates=("stance_slip_m_s",))
    t = res.table.set_index("variable")
    assert t.loc["stance_slip_m_s", "group"] == COVARIATES and res.k == 11
    assert abs(t.loc["stance_slip_m_s", "B"] - 30.0) < 4 * t.loc["stance_slip_m_s", "se"]
    assert list(res.groups["group"]) == [*GROUPS, COVARIATES]
    assert "stance_slip_m_s" not in regress_load(df).table["variable"].tolist()  # the paper's model by default
    with pytest.raises(UserError, match="--covariates"):
        regress_load(df, covariates=("nope",))
