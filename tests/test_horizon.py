"""Results do not depend on the horizon (DESIGN.md): with the LQR value as terminal cost, a 6 s
horizon gives the 4 s thresholds, strategies and costs (the tail after 4 s is near upright,
where the LQR value is the optimal cost-to-go)."""
import pytest

from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.study.one_push import run_push

HORIZONS = (4.0, 6.0)


def summaries(body, push, controller="ddp"):
    return [run_push(load_body(body), push, controller, BalanceSettings(horizon=h)).summary for h in HORIZONS]


@pytest.mark.parametrize("push", [15.0, 17.5])
def test_one_link_threshold_is_the_same_at_4_and_6_seconds(push):
    short, long = summaries("one_link", push)
    assert short.falls == long.falls == (push > 15.0)


@pytest.mark.parametrize("push, strategy", [(15.0, "ankle"), (17.5, "hip"), (-17.5, "ankle")])
def test_two_link_strategy_and_cost_are_the_same_at_4_and_6_seconds(push, strategy):
    short, long = summaries("two_link", push)
    assert short.horizon == 4.0 and long.horizon == 6.0
    assert not short.falls and not long.falls
    assert short.strategy == long.strategy == strategy
    assert long.cost == pytest.approx(short.cost, rel=1e-3)
