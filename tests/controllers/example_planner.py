"""A planner written against the public controller interface only, as a user would (the
example that docs/controllers.md includes): change lane at once with a quintic move, then drive
on. The other classes are the tests' bad controllers."""

# --8<-- [start:change_at_once]
from sumo_lc.controllers import Action, ControllerSummary, EgoModel, Phase
from sumo_lc.controllers.references import placed_at
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.planning.quintic import quintic_lane_change


class ChangeAtOnce:
    """Start a 3 s quintic lane change at the first step and track it to the end."""

    ego_model = EgoModel.PLANT

    def reset(self, setup):
        self.setup, self.move = setup, None

    def step(self, obs):
        if self.move is None:
            move = quintic_lane_change(obs.ego.speed_mps, 3.0, lateral_m=self.setup.lane_width_m,
                                       dt_s=self.setup.step_s, tail_s=60.0)
            self.move = placed_at(move, obs.time_s, obs.ego.x_m)
        return Action.track(self.move, Phase.LANE_CHANGE)

    def summary(self):
        return ControllerSummary(trigger_time_s=self.setup.start_time_s, planned_duration_s=3.0)
# --8<-- [end:change_at_once]


NOT_A_CLASS = 42


class NoEgoModel:
    def reset(self, setup): ...
    def step(self, obs): ...
    def summary(self): ...


class GivesUp:
    """Finds no plan at the first step (a planner's honest answer), without a reference."""

    ego_model = EgoModel.PLANT

    def reset(self, setup):
        pass

    def step(self, obs):
        return Action.give_up(Outcome.INFEASIBLE_PLAN, "no plan for this situation")

    def summary(self):
        return ControllerSummary()
