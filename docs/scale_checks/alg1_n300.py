"""N = 300: Algorithm 1 (budget mode) with sketched vs exact scores, log det over 20 draws."""
import numpy as np, time, sys, scipy.sparse as sp
from netfeat.io import load_problem
from netfeat.scores import leverage_scores
from netfeat.selection.sampling import draw_distinct
from netfeat.sparse import assemble
p = load_problem(sys.argv[1], validate=False)
budget = int(sys.argv[2]); k = int(sys.argv[3])
o = p.ordering
ex = leverage_scores(p, solver="sparse").r
def logdet(sel):
    return assemble(p.information_sparse(sel), None, o).factor().logdet
L_ex, L_sk, errs = [], [], []
for s in range(20):
    g = np.random.default_rng(1000 + s)
    sk = leverage_scores(p, solver="sketch", sketch_size=k, rng=s).r
    errs.append(np.median(np.abs(sk - ex) / ex))
    a, _, _ = draw_distinct(np.maximum(ex, 0), np.random.default_rng(s), budget, None)
    b, _, _ = draw_distinct(np.maximum(sk, 0), np.random.default_rng(s), budget, None)
    L_ex.append(logdet(a)); L_sk.append(logdet(b))
    print(s, errs[-1], L_ex[-1], L_sk[-1], flush=True)
L_ex, L_sk = np.array(L_ex), np.array(L_sk)
print("median rel err of scores over 20 sketches:", np.median(errs), "max", np.max(errs))
print("mean logdet exact", L_ex.mean(), "sketch", L_sk.mean(), "rel diff of means", abs(L_sk.mean() - L_ex.mean()) / abs(L_ex.mean()))
print("median per-draw rel diff", np.median(np.abs(L_sk - L_ex) / np.abs(L_ex)), "max", np.max(np.abs(L_sk - L_ex) / np.abs(L_ex)))
