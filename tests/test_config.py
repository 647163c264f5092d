"""The TOML loader (tmrac.config): what a file means, and errors that name the key and line.

Runs built from a config must be exactly (to 1e-12) the runs built directly with the tmrac
API; every reference-signal kind must give its formula's samples on the grid t_k = k dt; and
every bad file must raise ConfigError naming the key and the line it is on (line numbers here
are counted independently, from the text).
"""

import os
import textwrap

import numpy as np
import pytest

import tmrac
from tmrac.config import ConfigError, Signal, load_config, parse_config
from tmrac.examples import example1, example2

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIGS = os.path.join(HERE, "..", "examples", "configs")

BASE = textwrap.dedent("""\
    # a short Example 1
    [plant]
    A = [[1.0]]
    b = [0.5]
    x0 = [0.2]

    [reference]
    A = [[-5.0]]
    b = [2.0]

    [controller]
    kind = "state"
    dt = 1e-3
    tube = [-1.0, 1.0]
    gamma_i = 9.0
    gamma_p = 0.6
    Q = 5.0

    [run]
    t_final = 2.0
    r = 3.0
    """)


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def line_of(text, needle):
    """1-based line of the first line of ``text`` that starts with ``needle``."""
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith(needle))


def error_of(text):
    with pytest.raises(ConfigError) as info:
        parse_config(text)
    return info.value


# --- what a config means ------------------------------------------------------------------------


def test_example1_file_is_the_paper_example():
    cfg = load_config(os.path.join(CONFIGS, "example1.toml"))
    assert cfg.kind == "state" and cfg.tube == (-1.0, 1.0) and cfg.dt == 1e-3
    assert cfg.r.is_constant and cfg.r.value == 3.0 and cfg.t_final == 10.0
    ref = example1(r=3.0)
    res = cfg.simulate()
    for name in ("x", "xr", "u", "uc", "theta", "theta_c", "xr_lower", "xr_upper"):
        close(getattr(res, name), getattr(ref.tube, name))


def test_example2_file_is_the_paper_example_with_transfer_functions():
    cfg = load_config(os.path.join(CONFIGS, "example2.toml"))
    assert cfg.kind == "output" and cfg.params["order"] == 2
    num, den = cfg.plant.transfer_function()
    close(num, [1.0, 3.0])
    close(den, [1.0, 3.0, -10.0])
    ref = example2()
    res = cfg.simulate()
    for name in ("y", "yr", "u", "uc", "theta", "theta_c", "yr_lower", "yr_upper"):
        close(getattr(res, name), getattr(ref.tube, name))


def _direct(**kw):
    """BASE built with the tmrac API (``kw`` replaces controller arguments)."""
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    args = dict(dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=5.0)
    ctrl = tmrac.StateFeedbackTMRAC(ref, **dict(args, **kw))
    return tmrac.simulate(tmrac.LinearPlant([[1.0]], [0.5], x0=[0.2]), ctrl, r=3.0, t_final=2.0)


def test_config_run_equals_direct_simulate():
    cfg = parse_config(BASE)
    direct = _direct()
    res = cfg.simulate()
    assert res.n_steps == direct.n_steps == 2000
    for name in ("x", "u", "uc", "theta", "theta_c", "e"):
        close(getattr(res, name), getattr(direct, name))


def test_classical_when_tube_omitted_or_false():
    omitted = parse_config(BASE.replace("tube = [-1.0, 1.0]\n", ""))
    false = parse_config(BASE.replace("tube = [-1.0, 1.0]", "tube = false"))
    assert omitted.tube is None and false.tube is None
    res = false.simulate()
    assert not res.tube and np.all(res.uc == 0.0)
    close(res.u, omitted.simulate().u)


def test_scalar_and_matrix_gains_and_scalar_plant_shorthand_agree():
    scalars = parse_config(BASE.replace("A = [[1.0]]", "A = 1.0").replace("b = [0.5]", "b = 0.5"))
    matrices = parse_config(
        BASE.replace("gamma_i = 9.0", "gamma_i = [[9.0, 0.0], [0.0, 9.0]]")
        .replace("gamma_p = 0.6", "gamma_p = [[0.6, 0.0], [0.0, 0.6]]")
        .replace("Q = 5.0", "Q = [[5.0]]")
    )
    close(scalars.plant.A, [[1.0]])
    close(scalars.simulate().u, matrices.simulate().u)
    # and a gain that is not a multiple of I is used as given
    skew = parse_config(BASE.replace("gamma_i = 9.0", "gamma_i = [[9.0, 1.0], [1.0, 4.0]]"))
    direct = _direct(gamma_i=[[9.0, 1.0], [1.0, 4.0]])
    close(skew.simulate().u, direct.u)
    assert not np.allclose(direct.u, scalars.simulate().u)


def test_second_order_state_feedback_with_multiline_matrices():
    text = (
        BASE.replace(
            "A = [[1.0]]\nb = [0.5]\nx0 = [0.2]",
            "A = [[0.0, 1.0],\n     [2.0, -1.0]]\nb = [0.0, 1.0]",
        )
        .replace("A = [[-5.0]]\nb = [2.0]", "A = [[0.0, 1.0],\n     [-6.0, -5.0]]\nb = [0.0, 3.0]")
        .replace("Q = 5.0", "Q = [[2.0, 0.0],\n     [0.0, 1.0]]")
    )
    cfg = parse_config(text)
    ref = tmrac.ReferenceModel([[0.0, 1.0], [-6.0, -5.0]], [0.0, 3.0])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref, dt=1e-3, tube=(-1.0, 1.0), gamma_i=9.0, gamma_p=0.6, Q=[[2.0, 0.0], [0.0, 1.0]]
    )
    direct = tmrac.simulate(
        tmrac.LinearPlant([[0.0, 1.0], [2.0, -1.0]], [0.0, 1.0]), ctrl, r=3.0, t_final=2.0
    )
    close(cfg.simulate().x, direct.x)
    # a line after the multi-line arrays is still found
    err = error_of(text.replace("gamma_p = 0.6", "gamma_pp = 0.6"))
    assert f"(line {line_of(text, 'gamma_p')})" in str(err)


def test_output_feedback_state_space_equals_transfer_function():
    tf = load_config(os.path.join(CONFIGS, "example2.toml"))
    A, b, c = tf.plant.A, tf.plant.b, tf.plant.c
    text = (
        open(os.path.join(CONFIGS, "example2.toml"))
        .read()
        .replace(
            "num = [1.0, 3.0]\nden = [1.0, 3.0, -10.0]",
            f"A = {A.tolist()}\nb = {b.tolist()}\nc = {c.tolist()}",
        )
    )
    ss = parse_config(text.replace("t_final = 10.0", "t_final = 2.0"))
    assert ss.params["order"] == 2  # given; also the default (the plant's order)
    no_order = parse_config(text.replace("order = 2", ""))
    assert no_order.params["order"] == 2
    direct = tmrac.simulate(
        tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0]),
        tmrac.OutputFeedbackTMRAC(
            tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0]),
            order=2,
            lam=[1.0, 2.0],
            dt=1e-3,
            tube=(-1.0, 1.0),
            gamma_i=5.0,
            gamma_p=0.5,
        ),
        r=-2.0,
        t_final=2.0,
    )
    res = ss.simulate()
    close(res.y, direct.y)
    close(res.u, direct.u)


# --- signals ------------------------------------------------------------------------------------

T = np.arange(8000) * 1e-3  # t_final = 8 s


def _run_with(r, d=None):
    text = BASE.replace("t_final = 2.0", "t_final = 8.0").replace("r = 3.0", f"r = {r}")
    if d is not None:
        text += f"d = {d}\n"
    return parse_config(text)


@pytest.mark.parametrize(
    "spec, expected",
    [
        ("2.5", np.full(T.shape, 2.5)),
        ('{kind = "constant", value = -1.5}', np.full(T.shape, -1.5)),
        (
            '{kind = "step", amplitude = 2.0, time = 1.5, offset = 0.5}',
            np.where(T >= 1.5, 2.5, 0.5),
        ),
        ('{kind = "step", amplitude = 2.0}', np.full(T.shape, 2.0)),
        (
            '{kind = "square", amplitude = 2.0, period = 4.0, offset = 1.0}',
            np.where(np.mod(T, 4.0) < 2.0, 3.0, -1.0),
        ),
        (
            '{kind = "sine", amplitude = 1.5, frequency = 0.25, offset = 0.5, phase = 0.3}',
            0.5 + 1.5 * np.sin(2 * np.pi * 0.25 * T + 0.3),
        ),
    ],
)
def test_signal_samples(spec, expected):
    cfg = _run_with(spec)
    close(cfg.r.samples(cfg.time()), expected)
    res = cfg.simulate()
    close(res.r, expected)  # what the loop actually got


def test_square_wave_values_at_chosen_times():
    sq = Signal("square", {"amplitude": 2.0, "period": 4.0, "offset": 0.0})
    close(
        sq.samples([0.0, 1.0, 1.999, 2.001, 3.5, 4.001, 6.5]),
        [2.0, 2.0, 2.0, -2.0, -2.0, 2.0, -2.0],
    )


def test_disturbance_signal_reaches_the_loop():
    cfg = _run_with("3.0", d='{kind = "sine", amplitude = 0.5, frequency = 1.0}')
    res = cfg.simulate()
    close(res.d, 0.5 * np.sin(2 * np.pi * T))
    assert not np.allclose(res.u, _run_with("3.0").simulate().u)


def test_only_a_constant_has_a_value():
    assert _run_with("3.0").r.value == 3.0
    with pytest.raises(ValueError):
        _ = _run_with('{kind = "step", amplitude = 1.0}').r.value


# --- sweeps -------------------------------------------------------------------------------------


def test_sweep_table():
    cfg = parse_config(
        BASE + '[sweep]\nparameter = "gamma_i"\nvalues = [1.0, 3, [[9.0, 0.0], '
        "[0.0, 9.0]]]\nchunk = 2\n"
    )
    assert cfg.sweep.parameter == "gamma_i" and cfg.sweep.chunk == 2
    ctrls = cfg.sweep_controllers()
    assert len(ctrls) == 3
    for ctrl, g in zip(ctrls, (1.0, 3.0, 9.0)):
        close(cfg.simulate(ctrl).u, _direct(gamma_i=g).u)
    tubes = parse_config(BASE + '[sweep]\nparameter = "tube"\nvalues = [[-1, 1], [-2, 2], false]\n')
    assert [c.tube for c in tubes.sweep_controllers()] == [(-1.0, 1.0), (-2.0, 2.0), None]
    assert tubes.sweep.chunk == 1 and tubes.sweep.signals == ("u", "e")


def test_lines_after_a_multiline_array_that_looks_like_a_header():
    # "[[27.0]]" alone on a line reads like an array-of-tables header; it is inside the
    # values array, so chunk is still sweep.chunk on its own line.
    text = BASE + (
        '[sweep]\nparameter = "gamma_i"\nvalues = [\n  [[9.0, 0.0], [0.0, 9.0]],\n'
        "  [[27.0]]\n]  # 1 x 1: wrong shape, but found after chunk\n"
        'signals = ["u"]  # [not a header]\nchunk = 0\n'
    )
    err = error_of(text)
    assert (err.key, err.line) == ("sweep.chunk", line_of(text, "chunk"))


def test_sweep_errors_name_the_value():
    text = BASE + '[sweep]\nparameter = "gamma_i"\nvalues = [1.0, -3.0]\n'
    err = error_of(text)
    assert str(err).startswith("sweep.values: [1] = -3.0: gamma_i: must be positive definite")
    assert f"(line {line_of(text, 'values')})" in str(err)
    err = error_of(BASE + '[sweep]\nparameter = "gama_i"\nvalues = [1.0]\n')
    assert "sweep.parameter" in str(err) and "did you mean 'gamma_i'" in str(err)
    err = error_of(
        BASE.replace("r = 3.0", "r = 3.0\nrecord_every = 2")
        + '[sweep]\nparameter = "eps"\nvalues = [0.5]\n'
    )
    assert err.key == "run.record_every"


# --- errors -------------------------------------------------------------------------------------


def test_unknown_key_suggests_and_gives_line():
    text = BASE.replace("gamma_i = 9.0", "gama_i = 9.0")
    err = error_of(text)
    assert isinstance(err, ValueError)
    n = line_of(text, "gama_i")
    assert str(err) == f"controller.gama_i: unknown key (line {n}); did you mean gamma_i?"
    assert (err.key, err.line) == ("controller.gama_i", n)


def test_unknown_table_and_unknown_signal_key():
    text = BASE.replace("[run]", "[rnu]")
    err = error_of(text)
    assert str(err) == f"rnu: unknown table (line {line_of(text, '[rnu]')}); did you mean run?"
    text = BASE.replace("r = 3.0", 'r = {kind = "square", amplitude = 1.0, perod = 2.0}')
    err = error_of(text)
    assert str(err).startswith(
        "run.r.perod: unknown key for kind 'square' "
        f"(line {line_of(text, 'r =')}); did you mean period?"
    )


def test_wrong_shape_passes_tmrac_message_with_key_and_line():
    text = BASE.replace(
        "gamma_i = 9.0", "gamma_i = [[9.0, 0.0, 0.0], [0.0, 9.0, 0.0], [0.0, 0.0, 9.0]]"
    )
    err = error_of(text)
    assert str(err) == (
        f"controller.gamma_i: expected shape (2, 2), got (3, 3) (line {line_of(text, 'gamma_i')})"
    )
    text = BASE.replace("b = [0.5]", "b = [0.5, 1.0]")
    err = error_of(text)
    assert str(err) == f"plant.b: expected 1 entry, got 2 (line {line_of(text, 'b = [0.5, 1.0]')})"


def test_tmrac_parameter_names_map_back_to_keys():
    text = BASE.replace("A = [[-5.0]]", "A = [[5.0]]")  # tmrac calls it A_r
    err = error_of(text)
    assert err.key == "reference.A" and "must be Hurwitz" in str(err)
    assert err.line == line_of(text, "A = [[5.0]]")
    err = error_of(BASE.replace("tube = [-1.0, 1.0]", "tube = [1.0, -1.0]"))
    assert err.key == "controller.tube" and "exceeds upper bound" in str(err)


def test_missing_fields_and_tables():
    err = error_of(BASE.replace("gamma_i = 9.0\n", ""))
    assert str(err) == (
        "controller.gamma_i: missing required field (in table [controller] at "
        f"line {line_of(BASE, '[controller]')})"
    )
    err = error_of(BASE.replace("t_final = 2.0\n", ""))
    assert err.key == "run.t_final"
    err = error_of(BASE.split("[run]")[0])
    assert str(err) == "run: missing required table [run]"
    err = error_of(BASE.replace("A = [[1.0]]\nb = [0.5]\n", ""))
    assert err.key == "plant.A" and "num, den" in str(err)


def test_wrong_types():
    text = BASE.replace("dt = 1e-3", 'dt = "1e-3"')
    err = error_of(text)
    assert (
        str(err) == f"controller.dt: expected a number, got a string (line {line_of(text, 'dt')})"
    )
    err = error_of(BASE.replace("gamma_i = 9.0", "gamma_i = true"))
    assert err.key == "controller.gamma_i" and "got True" in str(err)
    err = error_of(BASE.replace("tube = [-1.0, 1.0]", "tube = true"))
    assert err.key == "controller.tube" and "[lower, upper] or false" in str(err)
    err = error_of(BASE.replace('kind = "state"', 'kind = "stat"'))
    assert err.key == "controller.kind" and "did you mean 'state'" in str(err)
    err = error_of(BASE.replace("[plant]", "plant = 3\n[plant2]"))  # a table expected
    assert err.key in ("plant", "plant2")


def test_unparsable_toml_gives_the_line():
    text = BASE.replace("dt = 1e-3", "dt = = 1e-3")
    err = error_of(text)
    assert str(err).startswith("invalid TOML:")
    assert f"line {line_of(text, 'dt')}" in str(err)


def test_kind_specific_keys():
    text = BASE.replace('kind = "state"', 'kind = "output"')
    err = error_of(text)
    assert (
        str(err)
        == f"controller.Q: only for kind = 'state', this is 'output' (line {line_of(text, 'Q')})"
    )
    text = BASE.replace("Q = 5.0", "lam = [1.0, 2.0]")
    assert error_of(text).key == "controller.lam"
    ex2 = open(os.path.join(CONFIGS, "example2.toml")).read()
    err = error_of(ex2.replace("lam = [1.0, 2.0]", ""))
    assert err.key == "controller.lam" and "missing required field" in str(err)
    err = error_of(ex2.replace("order = 2", "order = 3"))
    assert err.key == "controller.order" and err.line == line_of(ex2, "order")
    err = error_of(
        ex2.replace(
            "num = [1.0, 3.0]\nden = [1.0, 3.0, -10.0]",
            "A = [[0.0, 1.0], [10.0, -3.0]]\nb = [0.0, 1.0]",
        )
    )
    assert err.key == "plant.c" and "output feedback" in str(err)


def test_errors_found_only_when_running_are_config_errors():
    ex2 = open(os.path.join(CONFIGS, "example2.toml")).read()
    cfg = parse_config(ex2.replace("num = [1.0, 3.0]", "num = [1.0, -3.0]"))  # zero at +3
    with pytest.raises(ConfigError, match=r"^plant: is not minimum phase.*\(line \d+\)$"):
        cfg.simulate()


def test_load_config_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


def test_robust_keys_reach_the_controller():
    text = BASE.replace(
        "Q = 5.0\n",
        "Q = 5.0\nsigma = 0.1\ndead_zone = 0.01\nu_max = 3.5\nhedge = false\nparametrization = 2\n",
    )
    res = parse_config(text).simulate()
    ref = tmrac.ReferenceModel([[-5.0]], [2.0])
    ctrl = tmrac.StateFeedbackTMRAC(
        ref,
        dt=1e-3,
        tube=(-1.0, 1.0),
        gamma_i=9.0,
        gamma_p=0.6,
        Q=5.0,
        sigma=0.1,
        dead_zone=0.01,
        u_max=3.5,
        hedge=False,
        parametrization=2,
    )
    direct = tmrac.simulate(tmrac.LinearPlant([[1.0]], [0.5], x0=[0.2]), ctrl, r=3.0, t_final=2.0)
    close(res.u, direct.u)
    assert np.max(np.abs(res.u)) == pytest.approx(3.5)  # the limit was active
    err = error_of(text.replace("hedge = false", "hedge = 1"))
    assert err.key == "controller.hedge"


# --- [basis] (SPEC §11) ---------------------------------------------------------------------------


def test_wing_rock_file_is_example4_first_10_s():
    """examples/configs/wing_rock.toml: Example 4's plant, controller and basis (its W
    written to round-trip), so the run equals the library's own objects bit for bit."""
    from tmrac import examples

    cfg = load_config(os.path.join(CONFIGS, "wing_rock.toml"))
    assert isinstance(cfg.plant, tmrac.NonlinearPlant)
    np.testing.assert_array_equal(np.ravel(cfg.plant.W), examples.wing_rock_weights())
    res = cfg.simulate()
    t = np.arange(10_000) * 1e-3
    direct = tmrac.simulate(
        examples.wing_rock_plant(),
        examples._example4_controller(1e-3),
        r=np.where(t >= 5.0, 1.0, 0.0),
        t_final=10.0,
    )
    for name in ("x", "xr", "u", "uc", "theta", "theta_c", "phi"):
        np.testing.assert_array_equal(getattr(res, name), getattr(direct, name), err_msg=name)
    # The basis does its work: the rms tracking error is smaller than without it.
    linear = tmrac.simulate(
        examples.wing_rock_plant(),
        examples._example4_controller(1e-3, basis=False),
        r=np.where(t >= 5.0, 1.0, 0.0),
        t_final=10.0,
    )
    rms = lambda r: float(np.sqrt(np.mean(r.e[5000:] ** 2)))  # noqa: E731
    assert rms(res) < 0.8 * rms(linear)  # 0.097 vs 0.142 measured


WING = open(os.path.join(CONFIGS, "wing_rock.toml"), encoding="utf-8").read()


@pytest.mark.parametrize(
    "edit, key, message",
    [
        (lambda t: t.replace("[[3, 0], [0, 0]]", "[[-3, 0], [0, 0]]"), "basis.monomials", ">= 0"),
        (lambda t: t.replace("[[3, 0], [0, 0]]", "[[3, 0]]"), "basis.monomials", "[4]"),
        (lambda t: t.replace("constant = true", "constant = 1"), "basis.constant", "true or false"),
        (lambda t: t.replace("constant = true", "constnt = true"), "basis.constnt", "constant"),
        (lambda t: t + "\n[basis.rbf]\ncenters = [[0.0, 0.0]]\n", "basis.rbf", "sigmas"),
        (
            lambda t: t.replace("[basis]", "[basis]\nrbf = {centers = [[0.0]], sigmas = [1.0]}"),
            "basis.rbf",
            "centers must be (p, 2)",
        ),
        (lambda t: t.replace("[basis]\nconstant = true", "[basis]"), "plant.W", "(5, 1)"),
        (lambda t: t[: t.index("[basis]")] + t[t.index("[run]") :], "plant.W", "[basis]"),
    ],
)
def test_basis_table_errors_name_the_key(edit, key, message):
    with pytest.raises(ConfigError) as info:
        parse_config(edit(WING))
    text = str(info.value)
    assert text.startswith(key), text
    assert message in text, text


def test_basis_table_is_for_state_feedback_only():
    text = open(os.path.join(CONFIGS, "example2.toml"), encoding="utf-8").read()
    with pytest.raises(ConfigError, match=r"^basis.*only for kind = 'state'"):
        parse_config(text + "\n[basis]\nconstant = true\n")
