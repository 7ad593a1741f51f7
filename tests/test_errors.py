"""prt_cli.errors: messages name API parameters; the CLI renders the same error with flags."""

from __future__ import annotations

import numpy as np

from prt_cli import conventions
from prt_cli.commands.options import PARAM_FLAGS, flag_names
from prt_cli.errors import InputError, ParameterError


def test_api_wording_names_the_parameter_and_cli_wording_the_flag():
    e = ParameterError("{n_bands} must be between 1 and {hi}, got {got}", hi=16, got=17)
    assert str(e) == "n_bands must be between 1 and 16, got 17"
    assert e.message == str(e)
    assert e.params == ["n_bands"]
    assert e.render(flag_names("project")) == "--bands must be between 1 and 16, got 17"


def test_quoted_values_are_never_read_as_placeholders():
    e = ParameterError("{background} {text!r}: expected color:R,G,B", text="{n_bands}}{")
    assert e.render(PARAM_FLAGS) == "--background '{n_bands}}{': expected color:R,G,B"


def test_literal_messages_pass_through_and_the_path_leads():
    e = InputError("lat-long map must be 2:1, got 640x640", "campus.hdr")
    assert str(e) == "campus.hdr: lat-long map must be 2:1, got 640x640"
    assert InputError("unbalanced { brace").message == "unbalanced { brace"


def test_every_command_spells_an_input_maps_layout_the_same_and_can_rename_a_parameter():
    e = ParameterError("{layout} must be one of auto, latlong, got {got!r}", got="x")
    for command in ("project", "render", "view", "export", "prefilter"):
        assert e.render(flag_names(command)).startswith("--layout "), command
    sized = ParameterError("{size} must be a power of two, got {got}", got=3)
    assert sized.render(flag_names("export")).startswith("--specular-size ")
    assert sized.render(flag_names("prefilter")).startswith("--size ")


def test_limits_agree_with_numpy():
    assert conventions.FLOAT32_MAX == float(np.finfo(np.float32).max)
    assert conventions.MAX_SEED == np.iinfo(np.int64).max
