"""Study tables: studies, protocol snapshots, participant enrolment, condition runs (with
their order position and attempt), questionnaire answers (rehabctl.study).

Revision ID: 0002
Revises: 0001
Create Date: 2025-01-15
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(64), nullable=False, unique=True),
        sa.Column("title", sa.Text(), nullable=False),
        sa.Column("created_at", TZ, nullable=False),
    )
    op.create_table(
        "study_protocols",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("study_id", sa.Integer(), sa.ForeignKey("studies.id"), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.Column("source", sa.Text(), nullable=False),
        sa.Column("created_at", TZ, nullable=False),
        sa.UniqueConstraint("study_id", "sha256", name="uq_study_protocol"),
    )
    op.create_index("ix_study_protocols_study_id", "study_protocols", ["study_id"])
    op.create_table(
        "study_participants",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("study_id", sa.Integer(), sa.ForeignKey("studies.id"), nullable=False),
        sa.Column(
            "patient_id", sa.Integer(), sa.ForeignKey("patients.id"), nullable=False, unique=True
        ),
        sa.Column("sequence", sa.Integer(), nullable=False),
        sa.Column("condition_order", sa.JSON(), nullable=False),
        sa.Column("virtual", sa.Boolean(), nullable=False),
        sa.Column("model", sa.JSON(), nullable=True),
        sa.Column("enrolled_at", TZ, nullable=False),
        sa.UniqueConstraint("study_id", "sequence", name="uq_participant_sequence"),
    )
    op.create_index("ix_study_participants_study_id", "study_participants", ["study_id"])
    op.create_table(
        "study_condition_runs",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "participant_id",
            sa.Integer(),
            sa.ForeignKey("study_participants.id"),
            nullable=False,
        ),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("condition", sa.String(64), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column(
            "session_id", sa.Integer(), sa.ForeignKey("sessions.id"), nullable=False, unique=True
        ),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("started_at", TZ, nullable=False),
        sa.Column("recorded_at", TZ, nullable=True),
        sa.Column("answered_at", TZ, nullable=True),
        sa.UniqueConstraint("participant_id", "position", "attempt", name="uq_condition_attempt"),
    )
    op.create_index(
        "ix_study_condition_runs_participant_id", "study_condition_runs", ["participant_id"]
    )
    op.create_table(
        "study_answers",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("run_id", sa.Integer(), sa.ForeignKey("study_condition_runs.id"), nullable=False),
        sa.Column("item", sa.String(64), nullable=False),
        sa.Column("value", sa.Float(), nullable=False),
        sa.Column("respondent", sa.String(16), nullable=False),
        sa.Column("created_at", TZ, nullable=False),
        sa.UniqueConstraint("run_id", "item", name="uq_answer_item"),
    )
    op.create_index("ix_study_answers_run_id", "study_answers", ["run_id"])


def downgrade() -> None:
    for index, table in (
        ("ix_study_answers_run_id", "study_answers"),
        ("ix_study_condition_runs_participant_id", "study_condition_runs"),
        ("ix_study_participants_study_id", "study_participants"),
        ("ix_study_protocols_study_id", "study_protocols"),
    ):
        op.drop_index(index, table)
    for table in (
        "study_answers",
        "study_condition_runs",
        "study_participants",
        "study_protocols",
        "studies",
    ):
        op.drop_table(table)
