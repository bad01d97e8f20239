# ACT-FLEX service image: the wheel installed with the versions in requirements.lock, serving
# on 0.0.0.0:8000. Listening beyond loopback needs an API key in the store first
# (docs/deployment.md). The same image runs workers (`actflex worker --concurrency N`) against
# a shared PostgreSQL store: compose.yaml and docs/deployment.md.
FROM python:3.11-slim

WORKDIR /srv/actflex
# libgl/glib are not needed: OpenCV is the headless build and pybullet runs DIRECT.
COPY pyproject.toml setup.py MANIFEST.in README.md LICENSE CHANGELOG.md requirements.lock ./
COPY app ./app
COPY robot_templates ./robot_templates
COPY static ./static
# Not editable: the wheel carries static/ and robot_templates/ (app/_data).
RUN pip install --no-cache-dir -c requirements.lock ".[postgres]" && rm -rf /srv/actflex/*

WORKDIR /srv
ENV ACTFLEX_HOST=0.0.0.0 \
    ACTFLEX_PORT=8000 \
    ACTFLEX_DATABASE_URL=sqlite:////data/actflex.db
VOLUME ["/data"]
EXPOSE 8000 8080
CMD ["actflex", "serve"]
