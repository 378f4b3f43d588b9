"""A planned survey covers a generated rock face (buttresses, ledges) at the target GSD:
the planner's stand-off for rock turned 45° from the smoothed face is what makes it."""

from __future__ import annotations

import numpy as np

from outcrop.planning.survey_coverage import measure_coverage
from outcrop.planning.survey_faces import curved_face
from outcrop.planning.survey_plan import SurveyConfig, plan_survey


def coverage(seed: int, design_incidence_deg: float) -> tuple[float, int]:
    face = curved_face(np.random.default_rng(seed)).face
    rock = (face.vertices_W, face.triangles)
    config = SurveyConfig(gsd_m=0.002, design_incidence_deg=design_incidence_deg, ground_z_m=None)
    plan = plan_survey(face, config, rock)
    report = measure_coverage(face, plan.photos, config.camera, config.gsd, occluders=[rock])
    return report.coverage, len(plan.photos)


def test_a_curved_face_is_covered_three_times_at_the_target_gsd() -> None:
    covered, photos = coverage(31, 45.0)
    assert covered >= 0.95
    head_on, fewer = coverage(31, 0.0)  # the head-on stand-off misses the oblique rock
    assert head_on < covered - 0.1 and fewer < photos
