"""JSON encoding of messages, with errors that say what was wrong."""

from __future__ import annotations

from typing import TypeVar

from pydantic import BaseModel, ValidationError

from schemas.world import describe_errors

M = TypeVar("M", bound=BaseModel)


class DecodeError(ValueError):
    pass


def encode(message: BaseModel) -> bytes:
    return message.model_dump_json().encode()


def decode(model: type[M], payload: bytes) -> M:
    try:
        return model.model_validate_json(payload)
    except ValidationError as exc:
        raise DecodeError(f"not a valid {model.__name__}:\n{describe_errors(exc)}") from exc
    except UnicodeDecodeError as exc:
        raise DecodeError(f"not a valid {model.__name__}: payload is not UTF-8 JSON") from exc
