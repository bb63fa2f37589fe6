"""Virtual patients of the records: the seed a code stands for, and a virtual patient picked
up where its last recorded repetition left it (``rehabctl session run``, ``rehabctl study
run``)."""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..sim.patient import VirtualPatient
    from .store import SessionStore


def code_seed(code: str) -> int:
    """The seed of a patient or participant code without one of its own.

    Args:
        code: the pseudonymous code.

    Returns:
        The first 4 bytes of the code's SHA-256, little-endian (the same code, the same seed).
    """
    return int.from_bytes(hashlib.sha256(code.encode()).digest()[:4], "little")


def restore_patient(store: SessionStore, code: str, patient: VirtualPatient) -> None:
    """Set the virtual patient's state to that after the participant's last recorded
    repetition (if any).

    Args:
        store: the database.
        code: the participant's code.
        patient: the virtual patient to set (changed in place).
    """
    sessions = store.sessions(code)
    if not sessions:
        return
    reps = store.all_repetitions([s.id for s in sessions])
    for s in reversed(sessions):
        if reps[s.id]:
            state = (reps[s.id][-1].params.get("patient") or {}).get("state_after")
            if state:
                patient.set_state(state)
            return


def virtual_patient(store: SessionStore, code: str) -> VirtualPatient:
    """The patient as a virtual patient: its stored model's seed (or :func:`code_seed`), with
    the state after its last recorded repetition (:func:`restore_patient`).

    Args:
        store: the database.
        code: the patient's code.

    Returns:
        The virtual patient.

    Raises:
        NotFoundError: no such patient.
    """
    from ..sim.patient import VirtualPatient

    p = store.patient(code)
    seed = (p.model or {}).get("seed")
    vp = VirtualPatient.sample(int(code_seed(p.code) if seed is None else seed))
    restore_patient(store, p.code, vp)
    return vp
