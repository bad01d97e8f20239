# ACT-FLEX service image: the wheel installed with the versions in requirements.lock, serving
# on 0.0.0.0:8000 as an unprivileged user. Listening beyond loopback needs an API key in the
# store first (docs/deployment.md). The same image runs workers (`actflex worker
# --concurrency N`) against a shared PostgreSQL store: compose.yaml and docs/deployment.md.

# --- build: a virtual environment with the dependencies, then the project itself ---------
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml requirements.lock ./
# The dependencies alone, in a layer of their own: rebuilt only when these two files change,
# not on every change to the code.
RUN python -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; \
print('\n'.join(p['dependencies'] + p['optional-dependencies']['postgres']))" > deps.txt \
 && python -m venv /opt/actflex \
 && /opt/actflex/bin/pip install --no-cache-dir -c requirements.lock -r deps.txt
COPY setup.py MANIFEST.in README.md LICENSE CHANGELOG.md ./
COPY app ./app
COPY robot_templates ./robot_templates
COPY static ./static
# Not editable: the wheel carries static/ and robot_templates/ (app/_data).
RUN /opt/actflex/bin/pip install --no-cache-dir --no-deps .

# --- run: the environment, Tesseract for the drawings' text, no build tools, no root -------
FROM python:3.11-slim
# libgl/glib are not needed: OpenCV is the headless build and pybullet runs DIRECT.
RUN apt-get update \
 && apt-get install -y --no-install-recommends tesseract-ocr \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --create-home --uid 10001 actflex \
 && mkdir /data && chown actflex /data
COPY --from=build /opt/actflex /opt/actflex
ENV PATH=/opt/actflex/bin:$PATH \
    ACTFLEX_HOST=0.0.0.0 \
    ACTFLEX_PORT=8000 \
    ACTFLEX_DATABASE_URL=sqlite:////data/actflex.db
USER actflex
WORKDIR /home/actflex
VOLUME ["/data"]
EXPOSE 8000 8080
# /api/health answers everyone with 200 while the API serves.
HEALTHCHECK --interval=15s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=2).status != 200)"]
CMD ["actflex", "serve"]
