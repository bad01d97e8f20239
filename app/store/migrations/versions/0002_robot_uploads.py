"""Uploaded robot templates live in the store, so a worker on any host can load them.

`robottemplate` holds a template's YAML; its URDF and the files the URDF refers to (meshes)
are blobs, named in `files` by their path relative to the URDF.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "robottemplate",
        sa.Column("name", sa.String(), primary_key=True),
        sa.Column("template", sa.String(), nullable=False),
        sa.Column("urdf_sha256", sa.String(), sa.ForeignKey("blob.sha256"), nullable=True),
        sa.Column("files", sa.JSON(), nullable=True),
        sa.Column("created_at", sa.Float(), nullable=False),
    )


def downgrade() -> None:
    op.drop_table("robottemplate")
