"""Contact events grouped from a made-up run of the simulator's Contacts messages, every event
worked out by hand here:

    sim s   pairs in the message (depth, m)
    1.00    link6-branch 0.002
    1.04    link6-branch 0.005, link5-leaf 0
    1.08    link6-branch 0.006 and 0.001 (two points: the deeper counts)
    1.12    link5-leaf 0                       the branch's run ends: absent here
    1.16    link6-branch 0.003                 a new run; the leaf's ends
    2.00    base-post 0 (blocked)              nothing for 0.84 s before
    2.50    base-post 0                        0.5 s after its last: a new event (gap)
    2.54    base-post 0.001
    1.50    base-post 0                        the clock went back (a restored simulator)

    event  link       body      kind     first  last   depth
    1      link6      branch    wood     1.00   1.08   0.006
    2      link5      leaf      foliage  1.04   1.04   0
    3      link5      leaf      foliage  1.12   1.12   0
    4      link6      branch    wood     1.16   1.16   0.003
    5      base_link  post1     post     2.00   2.00   0
    6      base_link  post1     post     2.50   2.54   0.001
    7      base_link  post1     post     1.50   1.50   0
"""

from __future__ import annotations

from evaluation.contact_events import ContactEvent, ContactEvents, contact_figures
from schemas.base import Header, Time
from schemas.geometry import Vector3
from schemas.sim import Contact, Contacts

BRANCH = ("link6", "tree1/branch_0", "wood")
LEAF = ("link5", "tree1/leaf_2", "foliage")
POST = ("base_link", "post1", "post")


def _contact(pair: tuple[str, str, str], depth: float) -> Contact:
    link, body, kind = pair
    return Contact(body_a=link, body_b=body, position=Vector3(x=0.0, y=0.0, z=0.0),
                   normal_force=0.0, penetration_m=depth, kind=kind,
                   blocked=kind == "post")


def _message(t: float, *contacts: tuple[tuple[str, str, str], float]) -> Contacts:
    header = Header(stamp=Time(sec=0, nsec=0), source="sim", sequence=0)
    return Contacts(header=header, sim_time=t,
                    contacts=[_contact(pair, depth) for pair, depth in contacts])


MESSAGES = [
    _message(1.00, (BRANCH, 0.002)),
    _message(1.04, (BRANCH, 0.005), (LEAF, 0.0)),
    _message(1.08, (BRANCH, 0.006), (BRANCH, 0.001)),
    _message(1.12, (LEAF, 0.0)),
    _message(1.16, (BRANCH, 0.003)),
    _message(2.00, (POST, 0.0)),
    _message(2.50, (POST, 0.0)),
    _message(2.54, (POST, 0.001)),
    _message(1.50, (POST, 0.0)),
]


def _event(pair: tuple[str, str, str], first: float, last: float,
           depth: float) -> ContactEvent:
    return ContactEvent(*pair, first_s=first, last_s=last, max_depth_m=depth)


def test_a_run_of_messages_groups_into_the_events_worked_out_by_hand() -> None:
    events = ContactEvents()
    for message in MESSAGES:
        events.add(message)
    assert events.events() == [
        _event(BRANCH, 1.00, 1.08, 0.006),
        _event(LEAF, 1.04, 1.04, 0.0),
        _event(LEAF, 1.12, 1.12, 0.0),
        _event(BRANCH, 1.16, 1.16, 0.003),
        _event(POST, 2.00, 2.00, 0.0),
        _event(POST, 2.50, 2.54, 0.001),
        _event(POST, 1.50, 1.50, 0.0),
    ]


def test_the_figures_count_collisions_and_foliage_apart() -> None:
    events = ContactEvents()
    for message in MESSAGES:
        events.add(message)
    figures = contact_figures(events.events())
    # wood and posts: events 1, 4, 5, 6, 7; leaves: 2, 3
    assert (figures["collisions"], figures["foliage_contacts"], figures["fruit_contacts"]) == (
        5, 2, 0)
    assert [e["first_s"] for e in figures["contacts"]] == [1.0, 1.04, 1.12, 1.16, 2.0, 2.5, 1.5]
