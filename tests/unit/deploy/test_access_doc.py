"""docs/ARCHITECTURE.md's tables of who may do what on the fabric say exactly what
`access_control()` grants the fleet of deploy/fleet.toml: every user, flow, ACL message and key
expression, nothing more and nothing less, so the document cannot drift from the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from deploy.access import access_control
from deploy.fleet import default_fleet_path, load_fleet

DOC = Path(__file__).resolve().parents[3] / "docs" / "ARCHITECTURE.md"
SECTION = "### Who may do what on the fabric"
NAMED_SET = re.compile(r"\*([\w-]+)\* = (.+)")
TOKEN = re.compile(r"`([^`]+)`|\*([\w-]+)\*")
NOTHING = "—"

Grants = dict[tuple[str, str, str], set[str]]  # (user, flow, message) -> key expressions


def _section(text: str) -> str:
    start = text.index(SECTION)
    end = text.find("\n#", start + len(SECTION))
    return text[start:] if end == -1 else text[start:end]


def _tables(section: str) -> list[list[list[str]]]:
    """Each table's rows (the separator row left out), each row's cells."""
    tables: list[list[list[str]]] = []
    previous = ""
    for line in section.splitlines():
        if line.startswith("|"):
            if not previous.startswith("|"):
                tables.append([])
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            if not all(re.fullmatch(r"-+", cell) for cell in cells):
                tables[-1].append(cells)
        previous = line
    return tables


def _absolute(key: str, robot: str) -> str:
    """A key of the tables, as the router's rules write it."""
    if key.startswith(("orchard/", "replay/")):
        return key
    return f"orchard/{robot}/{key}"


def _keys(cell: str, named: dict[str, str], robot: str) -> set[str]:
    """The key expressions of a cell: backquoted keys and named sets, separated by commas, or
    nothing; any other text in it fails (the tables hold rules, the prose goes around them)."""
    if cell == NOTHING:
        return set()
    left = TOKEN.sub("", cell).replace(",", "").strip()
    assert not left, f"not a key, a named set or {NOTHING}: {left!r} in {cell!r}"
    keys: set[str] = set()
    for key, name in TOKEN.findall(cell):
        if name:
            assert name in named, f"the set *{name}* is not defined"
            keys |= _keys(named[name], named, robot)
        else:
            keys.add(_absolute(key, robot))
    return keys


def documented(text: str, robot: str, services: list[str]) -> Grants:
    section = _section(text)
    named = {m[1]: m[2] for line in section.splitlines()
             if (m := NAMED_SET.fullmatch(line.strip()))}
    tables = _tables(section)
    assert [table[0][0] for table in tables] == ["user (ingress)", "user (egress)"]
    grants: Grants = {}
    for table in tables:
        flow = re.fullmatch(r"user \((\w+)\)", table[0][0])[1]
        columns = [re.findall(r"`(\w+)`", head) for head in table[0][1:]]
        assert all(columns), f"a column of the {flow} table names no ACL message"
        for row in table[1:]:
            user = re.match(r"`([^`]+)`", row[0])[1]
            each = [name for name in services] if "<name>" in user else [None]
            for name in each:
                for messages, cell in zip(columns, row[1:], strict=True):
                    if name is not None:
                        cell = cell.replace("<name>", name)
                    keys = _keys(cell, named, robot)
                    for message in messages:
                        grants[(user.replace("<name>", name or ""), flow, message)] = keys
    return grants


def granted(acl: dict) -> Grants:
    rules = {rule["id"]: rule for rule in acl["rules"]}
    users = {subject["id"]: subject["usernames"] for subject in acl["subjects"]}
    grants: Grants = {}
    for policy in acl["policies"]:
        for user in (u for subject in policy["subjects"] for u in users[subject]):
            for rule in (rules[i] for i in policy["rules"]):
                assert rule["permission"] == "allow"
                for flow in rule["flows"]:
                    for message in rule["messages"]:
                        grants.setdefault((user, flow, message), set()).update(
                            rule["key_exprs"])
    return grants


@pytest.fixture(scope="module")
def fleet() -> tuple[str, list[str]]:
    fleet = load_fleet(default_fleet_path())
    return fleet.robot, list(fleet.enabled_services())


def test_the_documents_tables_are_the_routers_rules(fleet) -> None:
    robot, services = fleet
    acl = access_control(robot, services)
    assert acl["default_permission"] == "deny"
    doc, code = documented(DOC.read_text(), robot, services), granted(acl)
    assert {user for user, _, _ in doc} == {user for user, _, _ in code}
    for grant in sorted(doc.keys() | code.keys()):
        assert doc.get(grant, set()) == code.get(grant, set()), grant

