# Sourced by the scripts: the environment every run records and shares.
# LP_NUM_THREADS is fixed so lavapipe timings are comparable between runs.
export LP_NUM_THREADS="${LP_NUM_THREADS:-2}"
# Without a real GPU, select lavapipe explicitly (a machine with a GPU keeps
# the loader's full list and asperity prefers the GPU).
if [[ -z "${VK_ICD_FILENAMES:-}" && -z "${VK_DRIVER_FILES:-}" ]] && ! ls /usr/share/vulkan/icd.d/ 2>/dev/null | grep -qv lvp_icd; then
  lvp=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
  [[ -n "$lvp" ]] && export VK_ICD_FILENAMES="$lvp"
fi
