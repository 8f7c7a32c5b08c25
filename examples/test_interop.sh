#!/usr/bin/env bash
# Runs both Python interop scripts on a granrot run file and fails loudly if either fails.
#   examples/test_interop.sh RUN.mcap
# Uses $PYTHON if set (e.g. a venv with requirements.txt installed), else python3.
set -euo pipefail

if [[ $# -ne 1 ]]; then
    echo "usage: $0 RUN.mcap" >&2
    exit 2
fi
file=$1
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
python=${PYTHON:-python3}

if [[ ! -f $file ]]; then
    echo "test_interop: $file does not exist" >&2
    exit 1
fi
if ! "$python" -c 'import mcap, mcap_protobuf, foxglove_schemas_protobuf, zstandard' 2>/dev/null; then
    echo "test_interop: $python lacks the packages of $here/requirements.txt" >&2
    exit 1
fi

status=0
for script in read_run.py check_scene.py; do
    echo "== $script $file"
    if ! "$python" "$here/$script" "$file"; then
        echo "test_interop: FAILED: $script $file" >&2
        status=1
    fi
done
if [[ $status -ne 0 ]]; then
    exit $status
fi
echo "test_interop: OK"
