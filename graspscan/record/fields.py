"""How a field of the run's record is declared: how files record it, its command-line spelling, its length rule.

``recorded`` declares a field a file records (``Recorded``: its metadata
key, its identity key, its JSON types), ``unrecorded`` one no file records;
either may name the field's flag and option keyword, and a length field its
``lengths.LengthRule``. ``flag_of`` gives a field's command-line spelling.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

__all__ = ["BOOLEAN", "INTEGER", "LIST", "NONE", "NUMBER", "Recorded", "TEXT", "flag_of", "recorded", "unrecorded"]

TEXT, NUMBER, INTEGER, BOOLEAN, LIST, NONE = (str,), (int, float), (int,), (bool,), (list,), (type(None),)


@dataclass(frozen=True)
class Recorded:
    """How a file records one field of the record.

    key : the field's key in a grasps file's metadata (None: not recorded there)
    identity : its key in the run's identity (None: no part of it)
    types : the JSON types the metadata's value may have
    omit_none : the metadata leaves the key out when the value is None
    written : (the record's value, the metadata's) where they differ
    later : an option later versions added: when it is None (not given)
        neither the metadata nor the identity holds its key, so a run
        without it records, and resumes under, what it did before the
        option existed
    """

    key: str | None
    identity: str | None
    types: tuple
    omit_none: bool = False
    written: tuple[tuple[str, str], ...] = ()
    later: bool = False


def recorded(default, key: str | None, *, identity: str | None = "", types: tuple, omit_none: bool = False,
             written: dict | None = None, flag: str | None = None, option: str | None = None, factory=None,
             later: bool = False, length=None):
    """A record field and how files record it (``identity`` "" is ``key``); ``flag`` is its command-line spelling
    where it is not ``--NAME``, ``option`` its keyword for ``RunRecord.changed`` where it is not the field's name;
    ``later``: an option that is in no file or identity when not given (``Recorded.later``); ``length``: a length
    option's rule (``lengths.LengthRule``: read, resolved and checked against the object there)."""
    metadata = {"recorded": Recorded(key, key if identity == "" else identity, types, omit_none or later,
                                     tuple((written or {}).items()), later)}
    metadata.update({name: value for name, value in (("flag", flag), ("option", option), ("length", length))
                     if value is not None})
    if factory is not None:
        return field(default_factory=factory, metadata=metadata)
    return field(default=default, metadata=metadata)


def unrecorded(default, *, flag: str | None = None, option: str | None = None):
    """A field no file records (where the run runs, where it writes)."""
    metadata = {name: value for name, value in (("flag", flag), ("option", option)) if value is not None}
    return field(default=default, metadata=metadata)


def flag_of(part, name: str) -> str:
    """The command line's spelling of a field: ``--edge-clearance``, ``-n``."""
    found = {f.name: f for f in fields(part)}[name]
    return found.metadata.get("flag", "--" + name.replace("_", "-"))
