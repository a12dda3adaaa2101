# iasmon service image: the REST API (`iasmon serve`), the job workers (`iasmon worker`) and
# the one-shot migration (`iasmon db upgrade`) all run from this one image.
#
# Build from the repository root (the build context is the repo, .dockerignore keeps .venv,
# .git and caches out):
#     docker build -f docker/Dockerfile -t iasmon:0.1.0 .
# or let docker/compose.yaml build it. See the README, "Deploy".

# ---- build: a virtual environment with the project installed, non-editable --------------
FROM python:3.11-slim AS build

# Every dependency ships manylinux wheels for CPython 3.11 (numpy, scipy, numba/llvmlite,
# h5py, soundfile with its libsndfile, psycopg[binary] with its libpq), and the project is
# pure Python: no compiler is needed even here.
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /src
# The README's install, as `make install` runs it, without `-e` (the image has no source
# tree to edit) and without the `test` extra: no extra of pyproject.toml is needed at run
# time (`plots` draws the validation figures only).
COPY pyproject.toml README.md ./
COPY simulator ./simulator
COPY diagnostics ./diagnostics
COPY service ./service
COPY plaindata ./plaindata
COPY aotkernels ./aotkernels
RUN python -m venv /opt/venv \
    && /opt/venv/bin/python -m pip install . \
    && /opt/venv/bin/iasmon --help > /dev/null

# ---- run: the slim base, the virtual environment, an unprivileged user ------------------
FROM python:3.11-slim AS run

LABEL org.opencontainers.image.title="iasmon" \
      org.opencontainers.image.description="Condition monitoring of engine drivetrains from instantaneous angular speed" \
      org.opencontainers.image.licenses="MIT"

# The venv's interpreter is /usr/local/bin/python3.11 of the same base image.
COPY --from=build /opt/venv /opt/venv

# Data under /var/lib/iasmon; /var/lib/iasmon/traces is the trace store that compose mounts
# as a named volume shared by every api and worker container (a new named volume takes the
# directory's owner from the image, so the unprivileged user can write it).
RUN groupadd --system --gid 10001 iasmon \
    && useradd --system --uid 10001 --gid iasmon --home-dir /var/lib/iasmon --no-create-home \
       --shell /usr/sbin/nologin iasmon \
    && mkdir -p /var/lib/iasmon/traces /var/cache/iasmon/numba \
    && chown -R iasmon:iasmon /var/lib/iasmon /var/cache/iasmon

ENV PATH="/opt/venv/bin:${PATH}" \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    NUMBA_CACHE_DIR=/var/cache/iasmon/numba \
    IASMON_DATA_DIR=/var/lib/iasmon \
    IASMON_TRACE_DIR=/var/lib/iasmon/traces \
    IASMON_HOST=0.0.0.0 \
    IASMON_PORT=8000

USER 10001:10001
WORKDIR /var/lib/iasmon
EXPOSE 8000

# /health answers 200 when the database answers and the trace store takes files, 503
# otherwise; urlopen raises on either a refused connection or a 503 (exit status 1).
# Python's urllib because the slim image has no curl. Worker containers override it.
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('IASMON_PORT', '8000') + '/health', timeout=4)"]

ENTRYPOINT ["iasmon"]
CMD ["serve", "--host", "0.0.0.0"]
