"""What each kind of mission does, as the parts it is made of (journal.py names them): a tour
looks from every stop; basic and rm harvest at every stop reached; irm also harvests from grasp
stations planned by inverse reachability for what a stop ruled out; and in the paper's one-lane
protocol irm also relocates to view stations for what the lane's stops could not see, those in
the other lane visited once, on the way back round the row's end."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import partial
from typing import NamedTuple

from schemas.canopy import CanopyQuery
from schemas.harvest import ViewStation
from schemas.mission import MissionGoal, StopReport
from services.control.mission import Arrival, Mission
from services.control.tour import Stop


class Part(NamedTuple):
    """A part of the mission: its journal name and what doing it reports."""

    name: str
    run: Callable[[], list[StopReport]]


class Tour:
    """Drive to every stop and look."""

    def begin(self, mission: Mission, done: set[str]) -> None:
        """Before the first part (`done`: what a resumed mission's journal has done)."""

    def parts(self, mission: Mission, done: set[str]) -> Iterator[Part]:
        """The parts not yet done, in order; each is made when the one before has run."""
        for index, stop in enumerate(mission.stops):
            name = f"{stop.side}:{stop.tree_id}"
            if name in done:
                self.skip(mission, index, stop, done)
            else:
                yield Part(name, partial(self.at_stop, mission, index, stop))

    def skip(self, mission: Mission, index: int, stop: Stop, done: set[str]) -> None:
        """A stop a resumed mission's journal has done."""

    def at_stop(self, mission: Mission, index: int, stop: Stop) -> list[StopReport]:
        return [mission.arrive(index, stop, look=True).report]

    def end(self, mission: Mission) -> None:
        """After the last part, or the cancel."""


class Harvest(Tour):
    """basic and rm: harvest at every stop reached (its fruits perceived afresh)."""

    def at_stop(self, mission: Mission, index: int, stop: Stop) -> list[StopReport]:
        arrival = mission.arrive(index, stop, look=False)
        if not arrival.report.reached:
            return [arrival.report]
        return self.harvest_from(mission, index, arrival)

    def harvest_from(self, mission: Mission, index: int, arrival: Arrival) -> list[StopReport]:
        return [mission.harvest(arrival, new_tree=True)]


class StationHarvest(Harvest):
    """irm: then from grasp stations for the fruits the stop ruled out. Touring both lanes a
    stop's stations stay in its lane: the other lane's visit sees the rest from nearer than a
    drive round the row's end would."""

    keep_lane = True

    def harvest_from(self, mission: Mission, index: int, arrival: Arrival) -> list[StopReport]:
        report = mission.harvest(arrival, new_tree=True)
        return [report, *mission.stations(index, report, keep_lane=self.keep_lane)]


class Relocation(StationHarvest):
    """irm in one lane (the paper's protocol): after each stop, view stations for the canopy it
    left unseen, those in this lane at once and those in the other on the way back, each tree's
    in reverse order; perception's canopy record starts empty and ends in the recording."""

    keep_lane = False

    def __init__(self) -> None:
        self._far: list[tuple[int, ViewStation]] = []

    def begin(self, mission: Mission, done: set[str]) -> None:
        if not done:
            mission.canopy(CanopyQuery(reset=True))

    def parts(self, mission: Mission, done: set[str]) -> Iterator[Part]:
        yield from super().parts(mission, done)
        back = self._far[::-1]  # complete once every stop's part has run
        for index in dict.fromkeys(i for i, _ in back):
            stations = [s for i, s in back if i == index]
            yield Part(f"views:{mission.stops[index].tree_id}",
                       partial(self._far_views, mission, index, stations))

    def skip(self, mission: Mission, index: int, stop: Stop, done: set[str]) -> None:
        if f"views:{stop.tree_id}" not in done:
            self._far += [(index, s) for s in mission.view_stations(stop)[1]]

    def at_stop(self, mission: Mission, index: int, stop: Stop) -> list[StopReport]:
        reports = super().at_stop(mission, index, stop)
        if reports[0].reached:
            here, there = mission.view_stations(stop)
            for station in here:
                reports += mission.harvest_view(index, stop, station, far=False)
            self._far += [(index, station) for station in there]
        return reports

    def _far_views(self, mission: Mission, index: int,
                   stations: list[ViewStation]) -> list[StopReport]:
        reports: list[StopReport] = []
        for station in stations:
            if mission.canceled:
                break
            reports += mission.harvest_view(index, mission.stops[index], station, far=True)
        return reports

    def end(self, mission: Mission) -> None:
        mission.canopy(CanopyQuery())  # the recording's last word on what stayed unseen


def strategy_for(goal: MissionGoal) -> Tour:
    """The strategy of a mission goal's kind, system and sides."""
    if goal.kind != "harvest":
        return Tour()
    if goal.system != "irm":
        return Harvest()
    return Relocation() if goal.sides == "lane" else StationHarvest()
