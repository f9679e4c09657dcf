"""Named layouts of the packed arrays and the status codes (issue 11 item 5)."""

from __future__ import annotations

import pytest

from double_integrator_ros.core import kernels
from double_integrator_ros.core.compiled import field_names, int_codes, layout, rows
from double_integrator_ros.core.estimation import pipeline
from double_integrator_ros.core.estimation.pipeline import SampleStatus
from double_integrator_ros.core.params import PARAM_ROW


def test_layout_packs_fields_in_order() -> None:
    lay = layout('Row', ('X', 9), ('Q', 4), ('W', 1))
    assert (lay.X, lay.Q, lay.W, lay.SIZE) == (0, 9, 13, 14)
    assert field_names(lay) == ('X', 'Q', 'W')
    assert rows('R', 'A', 'B') == (0, 1, 2)
    with pytest.raises(ValueError, match='field Q must have a size >= 1, got 0'):
        layout('Row', ('X', 9), ('Q', 0))


def test_work_rows_hold_the_parameter_row_in_its_order() -> None:
    sr = kernels.SR
    assert [getattr(sr, n) - sr.EPS for n in field_names(PARAM_ROW)] == list(range(7))


def test_status_codes_and_classes_come_from_the_enum() -> None:
    codes = int_codes(SampleStatus)
    assert codes.REJECT_FRAME == SampleStatus.REJECT_FRAME == 12
    for s in SampleStatus:
        assert s.is_estimate == (s in pipeline.ESTIMATE_STATUSES)
        assert s.is_reject == s.name.startswith('REJECT_')
        assert not (s.is_estimate and s.is_reject)
        assert s.is_restart <= s.is_estimate
    assert pipeline.COUNT.GAP == max(SampleStatus) + 1
