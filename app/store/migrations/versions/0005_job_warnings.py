"""What a job was accepted despite: a nullable JSON column `warnings` of `job`
(app/store/tables.py), a list of sentences; today a placement outside the envelope the robot
proved, submitted with outside_envelope=accept. Jobs of earlier releases keep None.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-24
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("job", sa.Column("warnings", sa.JSON(), nullable=True))


def downgrade() -> None:
    # In place, never by copying the table as batch mode would: steps, events and trace rows
    # refer to `job`, and SQLite refuses to drop a table they refer to. SQLite drops a plain
    # column itself since 3.35.
    with op.batch_alter_table("job", recreate="never") as table:
        table.drop_column("warnings")
