# The dashboard in a container: slim Python 3.11, CPU-only torch, a non-root user.
#   docker build -t hrc-planner .
#   docker run -p 8501:8501 -v hrc-runs:/data hrc-planner
# The run history goes to HRC_DATABASE_URL (a SQLite file in the /data volume by default;
# a postgresql+psycopg:// URL works too, with the psycopg driver added to the image).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    HRC_DATABASE_URL=sqlite:////data/runs.sqlite

WORKDIR /app

# torch first, from the CPU index (no CUDA libraries), then the rest of the pinned requirements
COPY requirements.txt .
RUN pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu \
 && pip install -r requirements.txt

RUN useradd --create-home --uid 10001 hrc \
 && mkdir -p /data \
 && chown hrc:hrc /data
COPY --chown=hrc:hrc app.py ./
COPY --chown=hrc:hrc pages/ pages/
COPY --chown=hrc:hrc hrc_core/ hrc_core/
COPY --chown=hrc:hrc data/ data/
COPY --chown=hrc:hrc .streamlit/ .streamlit/

USER hrc
VOLUME ["/data"]
EXPOSE 8501
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
  CMD python -c "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8501/_stcore/health', timeout=4).status == 200 else 1)"

CMD ["streamlit", "run", "app.py", "--server.port", "8501", "--server.address", "0.0.0.0", "--server.headless", "true"]
