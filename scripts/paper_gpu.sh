#!/usr/bin/env bash
# The paper size end to end on a GPU machine: set-up with CUDA torch, device check and time estimate,
# then dvc repro, with f_e and f_r trained on every GPU through torchrun.
#   bash scripts/paper_gpu.sh            # all visible GPUs
#   NGPU=2 bash scripts/paper_gpu.sh     # fewer; TORCH_INDEX=... picks another CUDA wheel index
set -euo pipefail
cd "$(dirname "$0")/.."

NGPU=${NGPU:-$(nvidia-smi -L 2>/dev/null | grep -c '^GPU' || true)}
if [ "${NGPU:-0}" -lt 1 ]; then
  echo "paper_gpu: error: no NVIDIA GPU found (nvidia-smi -L lists none); the paper size needs one" >&2
  exit 2
fi
nvidia-smi --query-gpu=index,name,memory.total --format=csv,noheader

# 1. set-up, then the CUDA build of the pinned torch (setup.sh installs the CPU wheel)
bash scripts/setup.sh
TORCH_INDEX=${TORCH_INDEX:-https://download.pytorch.org/whl/cu128}
TORCH_VERSION=$(grep -E '^torch==' constraints.txt | cut -d= -f3)
.venv/bin/python -m pip install -q --force-reinstall --no-deps --index-url "$TORCH_INDEX" "torch==${TORCH_VERSION}"
.venv/bin/python -c "import torch; assert torch.cuda.is_available(), 'CUDA torch cannot see a GPU'; print('torch', torch.__version__, 'CUDA', torch.version.cuda)"
. .venv/bin/activate

# 2. the paper size (one line of params.yaml), device and time estimate
sed -i 's/^size: .*/size: paper/' params.yaml
python scripts/gpu_estimate.py --gpus "$NGPU"

# 3. the stages before training, then f_e and f_r on every GPU (recorded in dvc.lock by dvc commit)
dvc repro augment
for kind in env robot; do
  torchrun --standalone --nproc_per_node="$NGPU" "pipeline/train_${kind}.py"
  dvc commit -f -q "train_${kind}"
done

# 4. everything after training (evaluation, policy, report), then the models to a remote if one is set
dvc repro
if dvc remote list | grep -q .; then dvc push models/paper/env models/paper/robot; fi
echo "paper_gpu: done: reports/paper/README.md"
