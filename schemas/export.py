"""Write the JSON Schema of every message and of the world file: `python -m schemas.export DIR`.

The recorder embeds the same schemas in every MCAP file; docs/schemas/ holds them for readers,
and a test keeps that folder in step with the models.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from schemas.registry import all_models, json_schema, schema_name
from schemas.world import World


def schema_files() -> dict[str, str]:
    files = {_file_name(schema_name(m)): json_schema(m) for m in all_models()}
    files["orchard.World.json"] = json.dumps(World.model_json_schema(), sort_keys=True)
    return {name: json.dumps(json.loads(text), indent=2, sort_keys=True) + "\n"
            for name, text in files.items()}


def _file_name(name: str) -> str:
    return name.replace("[", ".").replace("]", "") + ".json"


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path("docs/schemas")
    out.mkdir(parents=True, exist_ok=True)
    for name, text in schema_files().items():
        (out / name).write_text(text)
    print(f"wrote {len(schema_files())} schemas to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
