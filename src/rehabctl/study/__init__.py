"""User studies as paper 002 ran them (docs/study.md): a protocol as data (conditions, their
order, repetitions, the questionnaire), running it participant by participant on the
sessions layer (every repetition a session record, the questionnaire after each condition),
virtual participants to test the whole pipeline, and the analysis (box plots in the layout of
paper 002's Fig. 14, medians and IQRs, Friedman and Wilcoxon signed-rank tests with Holm's
correction, CSV).

This package sits above :mod:`rehabctl.sessions`; nothing below imports it. Its tables live in
the session database (:mod:`.models`, created by the sessions layer's Alembic history).

Modules: :mod:`.protocol`, :mod:`.questionnaire`, :mod:`.design` (orders: fixed, Williams
Latin squares, random), :mod:`.store`, :mod:`.runner`, :mod:`.respondents` (terminal,
virtual), :mod:`.page` (the questionnaire on a viser page: the live app's), :mod:`.in_app` (a
study run inside the live app) with :mod:`.in_app_data` (its checks, the path's placement and
the lap series, no running app needed), :mod:`.virtual`, :mod:`.measures`, :mod:`.analysis`,
:mod:`.report` with :mod:`.report_figures`, :mod:`.cli`.
"""

from .design import williams
from .protocol import Condition, Order, Protocol, load, presets
from .questionnaire import NASA_TLX, PAPER002, AnswerError, Item, Questionnaire, Scale
from .respondents import ConditionContext, Respondent, TerminalRespondent, VirtualRespondent
from .runner import (
    RepetitionSource,
    ReplaySource,
    SimulatedSource,
    run_participant,
    simulate_participants,
)
from .store import ParticipantRecord, RunRecord, StudyRecord, StudyStore
from .virtual import AnswerModel, VirtualParticipant

__all__ = [
    "NASA_TLX",
    "PAPER002",
    "AnswerError",
    "AnswerModel",
    "Condition",
    "ConditionContext",
    "Item",
    "Order",
    "ParticipantRecord",
    "Protocol",
    "Questionnaire",
    "RepetitionSource",
    "ReplaySource",
    "Respondent",
    "RunRecord",
    "Scale",
    "SimulatedSource",
    "StudyRecord",
    "StudyStore",
    "TerminalRespondent",
    "VirtualParticipant",
    "VirtualRespondent",
    "load",
    "presets",
    "run_participant",
    "simulate_participants",
    "williams",
]
