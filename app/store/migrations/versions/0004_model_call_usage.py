"""What LLM observability shows first about a model call: why the model stopped, the model
the server says it ran, the input tokens it served from its cache, and what the call cost.

Four nullable columns of `modelcall` (app/store/tables.py): `finish_reason` ("stop",
"length", ...), `response_model`, `tokens_cached` and `cost` (from ACTFLEX_MODEL_PRICES when
the call was made). Rows of earlier releases keep None: nothing was known of them.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-24
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

COLUMNS = (("finish_reason", sa.String), ("response_model", sa.String),
           ("tokens_cached", sa.Integer), ("cost", sa.Float))


def upgrade() -> None:
    # batch mode: SQLite drops a column only by copying the table, and alembic does that
    with op.batch_alter_table("modelcall") as table:
        for name, kind in COLUMNS:
            table.add_column(sa.Column(name, kind(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("modelcall") as table:
        for name, _kind in reversed(COLUMNS):
            table.drop_column(name)
