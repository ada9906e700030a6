# ABBRA service image: `abbra serve` with the simulated robot, API + dashboard on port 8000.
#
#   docker build -t abbra .
#   docker run -p 8000:8000 -e ABBRA_API_TOKEN=change-me -v abbra-data:/data abbra
#
# Listening on 0.0.0.0 needs a token (ABBRA_API_TOKEN); for a throwaway local demo without
# one, run `... abbra serve --host 0.0.0.0 --db /data/abbra.db --insecure` instead.
# (Not built in CI here: the development machine has no Docker engine.)

FROM python:3.11-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY app ./app
RUN python -m venv /opt/venv && /opt/venv/bin/pip install --no-cache-dir .

FROM python:3.11-slim
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    ABBRA_WEB_DIR=/app/web \
    MPLCONFIGDIR=/tmp/matplotlib
RUN useradd --create-home --uid 10001 abbra \
    && mkdir -p /data /app \
    && chown abbra:abbra /data
COPY --from=build /opt/venv /opt/venv
COPY web /app/web
WORKDIR /app
USER abbra
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]
ENTRYPOINT ["abbra"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000", "--db", "/data/abbra.db"]
