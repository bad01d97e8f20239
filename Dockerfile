# ACT-FLEX service image: the same pinned install as `make run`, serving on 0.0.0.0:8000.
# Listening beyond loopback needs an API key in the store first (see the README, Docker).
# The same image runs workers (`actflex worker --concurrency N`) against a shared PostgreSQL
# store: compose.yaml, and the README's "Running on several machines".
FROM python:3.11-slim

WORKDIR /srv/actflex
# libgl/glib are not needed: OpenCV is the headless build and pybullet runs DIRECT.
COPY pyproject.toml README.md ./
COPY app ./app
COPY robot_templates ./robot_templates
COPY static ./static
# Editable, as `make` does: the service reads robot_templates/ and static/ next to app/.
RUN pip install --no-cache-dir -e .

ENV ACTFLEX_HOST=0.0.0.0 \
    ACTFLEX_PORT=8000 \
    ACTFLEX_DATABASE_URL=sqlite:////data/actflex.db
VOLUME ["/data"]
EXPOSE 8000 8080
CMD ["actflex", "serve"]
