# One image for every role: api, scheduler, worker (and the `certs` step of docker-compose.yml).
FROM python:3.11-slim
WORKDIR /app
# The dependencies first, from pyproject.toml alone: an edit of the sources rebuilds from their
# COPY on and reinstalls nothing (the list is the core's and the service extra's, read with tomllib)
COPY pyproject.toml ./
RUN python -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; print('\n'.join(p['dependencies'] + p['optional-dependencies']['service']))" > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt && rm /tmp/requirements.txt
COPY README.md ./
COPY pgtcore pgtcore
COPY worker worker
COPY service service
COPY api api
COPY figures figures
RUN pip install --no-cache-dir --no-deps .
# Not root: a process of the image that is taken over can write the studies and the certificates
# it is given, nothing of the image or the host. /data and /certs belong to it (named volumes
# take the ownership of their mount point from the image).
RUN useradd --system --uid 10001 --user-group --create-home --home-dir /home/pgt pgt \
    && mkdir -p /data /certs && chown pgt:pgt /data /certs
USER pgt
# the kernels compiled once, into a cache the user can write (Numba's NUMBA_CACHE_DIR)
ENV PGT_DATA_ROOT=/data NUMBA_CACHE_DIR=/home/pgt/numba-cache
RUN python -c "import pgtcore; p = pgtcore.Params(); pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), n_transient=1, n_record=2, parallel=False)"
EXPOSE 8000
# off loopback the service starts only with a real PGT_API_TOKEN (service/settings.py)
CMD ["python", "-m", "service", "--host", "0.0.0.0", "--port", "8000"]
