"""Delta_drop and Delta_gain of the default learner with paired 95 % intervals over the 20 held-out layouts."""
import json
import numpy as np
from scipy import stats

fm = json.load(open("cmp_im_fm/comparison.json"))["per_layout_S_ep"]
im = json.load(open("cmp_im_im/comparison.json"))["per_layout_S_ep"]


def ci(d):
    d = np.asarray(d)
    h = stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / np.sqrt(d.size)
    return d.mean(), d.mean() - h, d.mean() + h


s_im_im, s_im_fm, s_fm_fm = (np.asarray(x) for x in (im["default-IM"], fm["default-IM"], fm["default-FM"]))
drop = ci(s_im_im - s_im_fm)
gain = ci(s_fm_fm - s_im_fm)
out = {"S_IM(IM-trained)": s_im_im.mean(), "S_FM(IM-trained)": s_im_fm.mean(), "S_FM(FM-trained)": s_fm_fm.mean(),
       "S_IM(FM-trained)": float(np.mean(im["default-FM"])),
       "Delta_drop_pct": 100 * (s_im_im.mean() - s_im_fm.mean()) / s_im_im.mean(),
       "drop_paired": drop, "Delta_gain_pct": 100 * (s_fm_fm.mean() - s_im_fm.mean()) / s_im_fm.mean(),
       "gain_paired": gain}
print(json.dumps({k: (list(map(float, v)) if isinstance(v, tuple) else float(v)) for k, v in out.items()}, indent=1))
json.dump({k: (list(map(float, v)) if isinstance(v, tuple) else float(v)) for k, v in out.items()},
          open("deltas.json", "w"), indent=1)
