"""Episodic memory: one experience per finished step, for later jobs of the same robot.

`experience` keeps the step's robot, part and product signature, the grip that sealed
relative to the part's top face, the grips that did not and what a person answered
(app/store/memory.py). `job_id` names the job it came from without a foreign key: a memory
outlives the job's rows.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

INDEXED = ("job_id", "robot", "part_name", "created_at")


def upgrade() -> None:
    op.create_table(
        "experience",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("job_id", sa.String(), nullable=False),
        sa.Column("step_index", sa.Integer(), nullable=False),
        sa.Column("robot", sa.String(), nullable=False),
        sa.Column("signature", sa.JSON(), nullable=False),
        sa.Column("product", sa.String(), nullable=False),
        sa.Column("part_name", sa.String(), nullable=False),
        sa.Column("part_color", sa.String(), nullable=True),
        sa.Column("part_type", sa.String(), nullable=True),
        sa.Column("step_text", sa.String(), nullable=False),
        sa.Column("status", sa.String(), nullable=False),
        sa.Column("reason", sa.String(), nullable=True),
        sa.Column("grip_offset", sa.JSON(), nullable=True),
        sa.Column("grip_offset_m", sa.JSON(), nullable=True),
        sa.Column("failed_grips", sa.JSON(), nullable=True),
        sa.Column("answer", sa.String(), nullable=True),
        sa.Column("created_at", sa.Float(), nullable=False),
    )
    for column in INDEXED:
        op.create_index(f"ix_experience_{column}", "experience", [column])


def downgrade() -> None:
    for column in INDEXED:
        op.drop_index(f"ix_experience_{column}", table_name="experience")
    op.drop_table("experience")
