"""PyTorch reference data for darts' SCALE network (UNet of posmap features + shared MLP decoder).

Two layouts are built with seeded weights, with the parameter and buffer names darts uses:

* `darts`: the up blocks' normalization is BatchNorm2d(affine=False) followed by a plain per-channel
  affine (`unet.<blk>.bn.gamma`, `unet.<blk>.bn.beta`), i.e. the official conditional batch norm
  folded for one fixed latent code; the decoder has the color head (ShapeDecoderTexture-like).
* `official`: as qianlim/SCALE's lib/modules.py: conditional batch norm (`unet.<blk>.bn.conv_gamma`,
  `conv_beta`: Conv1d(256 -> C, 1)) applied to one latent code, and no color head (ShapeDecoder).

The official layout is made *equivalent* to the darts one: it shares every weight and its CBN convs
are random, the darts gamma/beta being set to conv_gamma(c), conv_beta(c); the script asserts that both
give the same eval outputs.

Conventions (also written into meta.json):
* All convs of the UNet are 4x4, stride 2, padding 1, without bias except `unet.upconvC5`.
* Down blocks: conv1 = conv only; conv2..conv4 = LeakyReLU(0.2) -> conv -> BN(affine=False);
  conv5 = LeakyReLU(0.2) -> conv. The official LeakyReLU is in-place, so the skip tensors d1..d4 that
  the up path concatenates are the *activated* ones, leaky_relu(d_k): the next down block's in-place
  activation overwrites d_k before it is concatenated. This script reproduces that explicitly.
* Up blocks: ReLU (not in-place) -> ConvTranspose2d (weight [in, out, 4, 4]) -> BN + affine (not on
  upconvC5) -> concat([x, skip], channel dim); skips: upconv1 <- d4, upconv2 <- d3, upconv3 <- d2,
  upconvC4 <- d1, upconvC5 none.
* Decoder: the official Conv1d(kernel 1) layers are stored as such (weight [out, in, 1]) and applied
  as Linear layers on rows. Input row = cat(feature[64], uv[2], pq[2]). Hidden layers:
  Linear -> BatchNorm1d (affine) -> Softplus(beta=1). conv5 takes cat([input, x4]). The residual,
  normal and color heads (conv6..8, conv6N..8N, conv6T..8T) branch from x5; the last layer of each
  has no BN and no activation, the color head ends in a sigmoid (darts uses conv8T there; the
  official ShapeDecoderTexture calls conv8N for its color output, a bug not reproduced).
* uv of a valid pixel at flat row-major index f: (row, col) / (R - 1), row = f // R, col = f % R.
  pq: M = 16 points, the 4x4 grid in [0, 1] with end points, p major: pq[i*4 + j] = (i/3, j/3).
* Outputs are per (b, k, m): rows of the MLP in that order (m fastest); normals are the raw head
  output (not normalized, not transformed into the local frame).
* The reference is computed in float64 from the float32 weights and inputs (so the reference's own
  rounding is negligible) and saved as float32; meta.json reports how far a float32 torch run is.

Usage: python scale_oracle.py --out DIR [--nf 32 --hsize 256 --res 32 --seed 0]
"""
import argparse
import copy
import json
import os
import shutil
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F
from safetensors.torch import save_file

LATENT_DIM = 256  # the official conditioning code size (cond_dim)
FEATURE_DIM = 64  # channels of the UNet output (output_nc_unet)
MLP_IN = FEATURE_DIM + 2 + 2  # feature + uv + pq
BATCH = 2
PQ_SIDE = 4  # 4x4 = 16 points per patch
UP_BLOCKS = ("upconv1", "upconv2", "upconv3", "upconvC4")  # the normalized up blocks (not C5)


# ----------------------------------------------------------------------------------------- UNet


class DownBlock(nn.Module):
    """[LeakyReLU(0.2)] -> Conv2d(4, 2, 1, no bias) -> [BatchNorm2d(affine=False)]."""

    def __init__(self, cin, cout, activate, norm):
        super().__init__()
        self.activate = activate
        self.conv = nn.Conv2d(cin, cout, 4, 2, 1, bias=False)
        if norm:
            self.bn = nn.BatchNorm2d(cout, affine=False)

    def forward(self, x):
        # Not in-place here; the caller concatenates leaky_relu(d_k) as the official in-place op implies.
        if self.activate:
            x = F.leaky_relu(x, 0.2)
        x = self.conv(x)
        if hasattr(self, "bn"):
            x = self.bn(x)
        return x


class AffineBatchNorm(nn.Module):
    """darts: BatchNorm2d(affine=False) (`bn`) then a per-channel affine (`gamma`, `beta`)."""

    def __init__(self, channels):
        super().__init__()
        self.bn = nn.BatchNorm2d(channels, affine=False)
        self.gamma = nn.Parameter(torch.ones(channels))
        self.beta = nn.Parameter(torch.zeros(channels))

    def forward(self, x, cond=None):
        return self.gamma.view(1, -1, 1, 1) * self.bn(x) + self.beta.view(1, -1, 1, 1)


class ConditionalBatchNorm(nn.Module):
    """official: BatchNorm2d(affine=False) then gamma = conv_gamma(c), beta = conv_beta(c) (Conv1d 256 -> C)."""

    def __init__(self, channels):
        super().__init__()
        self.conv_gamma = nn.Conv1d(LATENT_DIM, channels, 1)
        self.conv_beta = nn.Conv1d(LATENT_DIM, channels, 1)
        self.bn = nn.BatchNorm2d(channels, affine=False)

    def forward(self, x, cond):
        c = cond.unsqueeze(2)  # [B, 256, 1], one code per batch item
        gamma = self.conv_gamma(c).unsqueeze(-1)  # [B, C, 1, 1]
        beta = self.conv_beta(c).unsqueeze(-1)
        return gamma * self.bn(x) + beta


class UpBlock(nn.Module):
    """ReLU -> ConvTranspose2d(4, 2, 1) (`up`) -> [normalization (`bn`)] -> [concat skip]."""

    def __init__(self, cin, cout, norm=None, bias=False):
        super().__init__()
        self.up = nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=bias)
        if norm is not None:
            self.bn = norm(cout)

    def forward(self, x, cond=None, skip=None):
        x = self.up(F.relu(x))
        if hasattr(self, "bn"):
            x = self.bn(x, cond)
        if skip is not None:
            x = torch.cat([x, skip], 1)
        return x


class UNet(nn.Module):
    """UnetCond5DS: 5 stride-2 downsamplings (32 -> 1 for res 32) and 5 upsamplings back."""

    def __init__(self, nf, norm):
        super().__init__()
        self.conv1 = DownBlock(3, nf, activate=False, norm=False)
        self.conv2 = DownBlock(nf, 2 * nf, activate=True, norm=True)
        self.conv3 = DownBlock(2 * nf, 4 * nf, activate=True, norm=True)
        self.conv4 = DownBlock(4 * nf, 8 * nf, activate=True, norm=True)
        self.conv5 = DownBlock(8 * nf, 8 * nf, activate=True, norm=False)
        self.upconv1 = UpBlock(8 * nf, 8 * nf, norm)
        self.upconv2 = UpBlock(16 * nf, 4 * nf, norm)
        self.upconv3 = UpBlock(8 * nf, 2 * nf, norm)
        self.upconvC4 = UpBlock(4 * nf, nf, norm)
        self.upconvC5 = UpBlock(2 * nf, FEATURE_DIM, None, bias=True)

    def forward(self, x, cond=None):
        d1 = self.conv1(x)
        d2 = self.conv2(d1)
        d3 = self.conv3(d2)
        d4 = self.conv4(d3)
        d5 = self.conv5(d4)
        # The official in-place LeakyReLU of conv{k+1} overwrites d_k, so the skip is leaky_relu(d_k).
        s1, s2, s3, s4 = (F.leaky_relu(d, 0.2) for d in (d1, d2, d3, d4))
        u1 = self.upconv1(d5, cond, s4)
        u2 = self.upconv2(u1, cond, s3)
        u3 = self.upconv3(u2, cond, s2)
        u4 = self.upconvC4(u3, cond, s1)
        return self.upconvC5(u4, cond)


# ------------------------------------------------------------------------------------ decoder


class Decoder(nn.Module):
    """ShapeDecoder (+ color head when `color`): Conv1d(k=1) layers applied as Linear on rows [N, C]."""

    def __init__(self, hsize, color):
        super().__init__()
        self.color = color
        h = hsize
        layers = {"conv1": (MLP_IN, h), "conv2": (h, h), "conv3": (h, h), "conv4": (h, h),
                  "conv5": (MLP_IN + h, h), "conv6": (h, h), "conv7": (h, h), "conv8": (h, 3),
                  "conv6N": (h, h), "conv7N": (h, h), "conv8N": (h, 3)}
        norms = ["bn1", "bn2", "bn3", "bn4", "bn5", "bn6", "bn7", "bn6N", "bn7N"]
        if color:
            layers.update({"conv6T": (h, h), "conv7T": (h, h), "conv8T": (h, 3)})
            norms += ["bn6T", "bn7T"]
        for name, (cin, cout) in layers.items():
            setattr(self, name, nn.Conv1d(cin, cout, 1))
        for name in norms:
            setattr(self, name, nn.BatchNorm1d(h))

    def lin(self, name, x):
        conv = getattr(self, name)
        return F.linear(x, conv.weight.squeeze(-1), conv.bias)

    def hidden(self, k, x):
        """Linear -> BatchNorm1d over the rows -> Softplus(beta=1)."""
        return F.softplus(getattr(self, "bn" + k)(self.lin("conv" + k, x)))

    def forward(self, x):
        x1 = self.hidden("1", x)
        x2 = self.hidden("2", x1)
        x3 = self.hidden("3", x2)
        x4 = self.hidden("4", x3)
        x5 = self.hidden("5", torch.cat([x, x4], 1))
        out = {"residuals": self.lin("conv8", self.hidden("7", self.hidden("6", x5))),
               "normals": self.lin("conv8N", self.hidden("7N", self.hidden("6N", x5)))}
        if self.color:
            out["colors"] = torch.sigmoid(self.lin("conv8T", self.hidden("7T", self.hidden("6T", x5))))
        return out


class Scale(nn.Module):
    """`unet` + `map2Dto3D`. layout 'darts' (folded affine, color head) or 'official' (CBN, no color)."""

    def __init__(self, layout, nf, hsize):
        super().__init__()
        assert layout in ("darts", "official")
        self.layout = layout
        norm = AffineBatchNorm if layout == "darts" else ConditionalBatchNorm
        self.unet = UNet(nf, norm)
        self.map2Dto3D = Decoder(hsize, color=(layout == "darts"))

    def forward(self, posmap, valid, uv, pq, latent=None):
        """posmap [B,3,R,R], valid [K] flat indices, uv [K,2], pq [M,2], latent [256] (official).

        Returns features [B,64,R,R] and residuals/normals(/colors) [B,K,M,3].
        """
        b = posmap.shape[0]
        cond = None if latent is None else latent.view(1, -1).expand(b, -1)
        features = self.unet(posmap, cond)
        out = self.decode(features, valid, uv, pq)
        out["features"] = features
        return out

    def decode(self, features, valid, uv, pq):
        """Gathers the features [B,64,R,R] at the valid pixels, runs the MLP on the B*K*M rows."""
        b, k, m = features.shape[0], valid.shape[0], pq.shape[0]
        pix = features.flatten(2)[:, :, valid].transpose(1, 2)  # [B, K, 64]
        rows = torch.cat([pix.unsqueeze(2).expand(b, k, m, FEATURE_DIM),
                          uv.view(1, k, 1, 2).expand(b, k, m, 2),
                          pq.view(1, 1, m, 2).expand(b, k, m, 2)], 3)
        out = self.map2Dto3D(rows.reshape(b * k * m, MLP_IN))
        return {name: t.view(b, k, m, 3) for name, t in out.items()}


# ------------------------------------------------------------------------------- seeded weights


def randomize(model):
    """Makes eval-mode BN and the folding matter: random running stats, affines and CBN convs.

    Uses torch's global generator (seeded by the caller)."""
    with torch.no_grad():
        for mod in model.modules():
            if isinstance(mod, (nn.BatchNorm1d, nn.BatchNorm2d)):
                mod.running_mean.normal_(0.0, 0.1)
                mod.running_var.uniform_(0.5, 1.5)
                if mod.affine:
                    mod.weight.normal_(1.0, 0.1)
                    mod.bias.normal_(0.0, 0.1)
            elif isinstance(mod, AffineBatchNorm):
                mod.gamma.normal_(1.0, 0.1)
                mod.beta.normal_(0.0, 0.1)
            elif isinstance(mod, ConditionalBatchNorm):
                # gamma = W c + b with c ~ N(0, 1)^256: W ~ N(0, 0.1/16) gives gamma - b of std ~0.1.
                mod.conv_gamma.weight.normal_(0.0, 0.1 / 16)
                mod.conv_gamma.bias.normal_(1.0, 0.1)
                mod.conv_beta.weight.normal_(0.0, 0.1 / 16)
                mod.conv_beta.bias.normal_(0.0, 0.1)


def build_models(nf, hsize):
    """The darts model and its equivalent official model (float32), and the latent code [256]."""
    darts = Scale("darts", nf, hsize)
    randomize(darts)
    official = Scale("official", nf, hsize)
    randomize(official)  # random CBN convs (and running stats, overwritten just below)
    shared = {k: v for k, v in darts.state_dict().items() if k in official.state_dict()}
    missing, _ = official.load_state_dict(shared, strict=False)
    assert all(".conv_gamma." in k or ".conv_beta." in k for k in missing), missing
    latent = torch.randn(LATENT_DIM)
    with torch.no_grad():
        for blk in UP_BLOCKS:
            cbn = getattr(official.unet, blk).bn
            folded = getattr(darts.unet, blk).bn
            c = latent.double()
            folded.gamma.copy_(cbn.conv_gamma.weight[:, :, 0].double() @ c + cbn.conv_gamma.bias.double())
            folded.beta.copy_(cbn.conv_beta.weight[:, :, 0].double() @ c + cbn.conv_beta.bias.double())
    return darts, official, latent


def make_input(res, valid_fraction):
    """Seeded posmap [B,3,R,R] (zero off the valid pixels), valid [K], uv [K,2], pq [M,2]."""
    n = res * res
    valid = torch.sort(torch.randperm(n)[: int(round(valid_fraction * n))]).values  # int64
    mask = torch.zeros(n)
    mask[valid] = 1.0
    posmap = (0.5 * torch.randn(BATCH, 3, n) * mask).view(BATCH, 3, res, res)
    return posmap, valid, pixel_uv(valid, res), pq_grid(PQ_SIDE)


def pixel_uv(valid, res):
    """uv of flat row-major pixel indices: (row, col) / (R - 1)."""
    return torch.stack([valid // res, valid % res], 1).float() / (res - 1)


def pq_grid(side):
    """side x side grid in [0,1] with end points, p major: pq[i*side + j] = (i, j) / (side - 1)."""
    t = torch.arange(side).float() / (side - 1)
    return torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)


def count(module):
    return sum(p.numel() for p in module.parameters())


def max_rel(a, b):
    """max |a - b| / max(|b|_inf, tiny)"""
    return float((a.double() - b.double()).abs().max() / b.double().abs().max().clamp_min(1e-30))


# ------------------------------------------------------------------------------------------ main


def f32(tensors):
    return {k: (v.detach().float() if v.is_floating_point() else v.detach()).contiguous()
            for k, v in tensors.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="output directory (written as OUT.tmp, then renamed)")
    ap.add_argument("--nf", type=int, default=32, help="UNet base filter count (official: 32)")
    ap.add_argument("--hsize", type=int, default=256, help="MLP hidden size (official: 256)")
    ap.add_argument("--res", type=int, default=32,
                    help="posmap resolution; 5 stride-2 downsamplings, so a multiple of 32")
    ap.add_argument("--seed", type=int, default=0, help="torch.manual_seed for weights and input")
    ap.add_argument("--valid-fraction", type=float, default=0.6,
                    help="share of the R*R pixels that are valid (the outputs scale with it)")
    args = ap.parse_args()
    if args.res % 32 != 0:
        ap.error("--res must be a multiple of 32 (5 stride-2 downsamplings)")
    if not 0.0 < args.valid_fraction <= 1.0:
        ap.error("--valid-fraction must be in (0, 1]")
    t0 = time.time()
    torch.manual_seed(args.seed)

    darts, official, latent = build_models(args.nf, args.hsize)
    posmap, valid, uv, pq = make_input(args.res, args.valid_fraction)
    k, m = valid.numel(), pq.shape[0]
    shape = (BATCH, k, m, 3)
    loss_a, loss_b, loss_c = torch.randn(shape), torch.randn(shape), torch.randn(shape)

    # ---- eval outputs: float64 reference from the float32 weights, plus a float32 run for meta
    d64, o64 = copy.deepcopy(darts).double().eval(), copy.deepcopy(official).double().eval()
    x64 = (posmap.double(), valid, uv.double(), pq.double())
    with torch.no_grad():
        eval_d = d64(*x64)
        eval_o = o64(*x64, latent=latent.double())
        eval_d32 = copy.deepcopy(darts).eval()(posmap, valid, uv, pq)
    for name in ("features", "residuals", "normals"):
        diff = float((eval_d[name] - eval_o[name]).abs().max())
        assert diff < 1e-6, f"darts and official layouts differ on {name}: {diff}"
    equivalence = {n: float((eval_d[n] - eval_o[n]).abs().max()) for n in ("features", "residuals", "normals")}
    f32_vs_f64 = {n: max_rel(eval_d32[n], eval_d[n]) for n in eval_d}

    # ---- one training step of the darts layout (batch statistics), float64
    d64.train()
    out = d64(*x64)
    loss = ((out["residuals"] * loss_a.double()).mean() + (out["normals"] * loss_b.double()).mean()
            + (out["colors"] * loss_c.double()).mean() + 0.1 * (out["residuals"] ** 2).mean())
    loss.backward()
    grads = {name: p.grad for name, p in d64.named_parameters()}
    assert all(g is not None for g in grads.values())
    # Biases followed directly by a train-mode BN (MLP hidden Linear biases; upconvC5's bias, whose
    # per-channel shift bn1 removes) have an analytically zero gradient: only round-off is saved.
    gmax = max(float(g.abs().max()) for g in grads.values())
    zero_grads = sorted(n for n, g in grads.items() if float(g.abs().max()) < 1e-9 * gmax)
    grads["loss"] = loss.detach().view(1)
    running = {name: b for name, b in d64.named_buffers()}

    # ---- write
    out_dir = os.path.abspath(args.out)
    tmp = out_dir + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    save_file(f32(dict(darts.state_dict())), os.path.join(tmp, "darts.safetensors"))
    official_state = official.state_dict()
    save_file(f32(dict(official_state)), os.path.join(tmp, "official.safetensors"))
    # A fresh Adam: its state_dict has param_groups and an empty `state` (no step taken).
    adam = torch.optim.Adam(official.parameters(), lr=3e-4)
    torch.save({"epoch": 3, "model_state": official_state, "optimizer_state": adam.state_dict()},
               os.path.join(tmp, "official.pt"))
    torch.save({"epoch": 3, "latent_codes": {"weight": latent.view(1, LATENT_DIM).clone()}},
               os.path.join(tmp, "official_latent.pt"))
    save_file(f32({"posmap": posmap, "valid": valid, "uv": uv, "pq": pq,
                   "loss_a": loss_a, "loss_b": loss_b, "loss_c": loss_c}),
              os.path.join(tmp, "input.safetensors"))
    save_file(f32(eval_d), os.path.join(tmp, "eval_darts.safetensors"))
    save_file(f32(eval_o), os.path.join(tmp, "eval_official.safetensors"))
    save_file(f32(grads), os.path.join(tmp, "grads_darts.safetensors"))
    save_file(f32(running), os.path.join(tmp, "after_step_running.safetensors"))

    def split(model):
        return {"unet": count(model.unet), "mlp": count(model.map2Dto3D), "total": count(model)}

    meta = {
        "nf": args.nf, "hsize": args.hsize, "res": args.res, "B": BATCH, "K": k, "M": m,
        "seed": args.seed, "valid_fraction": args.valid_fraction, "torch": torch.__version__,
        "params": {"darts": split(darts), "official": split(official)},
        "loss": float(loss.detach()),
        "loss_definition": "mean(residuals*loss_a) + mean(normals*loss_b) + mean(colors*loss_c)"
                           " + 0.1*mean(residuals**2), means over all B*K*M*3 elements,"
                           " darts layout in train mode",
        "zero_gradient_params": zero_grads,
        "zero_gradient_note": "analytically zero in train mode (a bias followed by batch-statistics BN);"
                              " the saved values are round-off (~1e-17): compare them with an absolute"
                              " tolerance",
        "equivalence_max_abs_diff_darts_vs_official": equivalence,
        "float32_torch_vs_reference_max_rel_diff": f32_vs_f64,
        "conventions": {
            "precision": "reference computed in float64 from the float32 weights/inputs; all floats"
                         " saved as float32",
            "num_batches_tracked": "saved as int64 in darts/official.safetensors (0) and"
                                   " after_step_running.safetensors (1)",
            "unet": "convs 4x4 stride 2 pad 1, no bias except upconvC5; conv1 = conv; conv2..4 ="
                    " LeakyReLU(0.2) -> conv -> BN(affine=False); conv5 = LeakyReLU(0.2) -> conv;"
                    " up = ReLU -> ConvTranspose2d (weight [in,out,4,4]) -> BN(affine=False) ->"
                    " affine -> concat([x, skip]); skips upconv1<-d4, upconv2<-d3, upconv3<-d2,"
                    " upconvC4<-d1, upconvC5 none",
            "skips": "the skips are leaky_relu(d_k) (0.2), not d_k: the official LeakyReLU is in-place",
            "darts_affine": "gamma/beta = conv_gamma/conv_beta weight[:,:,0] @ c + bias of the"
                            " official model, c = official_latent.pt latent_codes.weight[0]",
            "decoder": "Conv1d k=1 weights [out,in,1] used as Linear on rows; input row ="
                       " cat(feature64, uv2, pq2); hidden = Linear -> BatchNorm1d(affine, eps 1e-5)"
                       " -> Softplus(beta=1); conv5 input = cat([input, x4]); heads from x5:"
                       " conv6,7,8 residuals; conv6N,7N,8N normals; conv6T,7T,8T colors (sigmoid,"
                       " darts only); last layers without BN/activation",
            "rows": "MLP rows ordered (b, k, m), m fastest; outputs [B,K,M,3]",
            "uv": "valid pixel flat index f (row-major): uv = (f // R, f % R) / (R - 1)",
            "pq": "pq[i*4+j] = (i/3, j/3)",
            "valid": "sorted first round(valid_fraction*R*R) of a seeded permutation (int64); posmap zero"
                     " elsewhere",
            "normals": "raw head output, not normalized, not transformed",
            "train_step": "BN normalizes with batch statistics (biased variance); running stats"
                          " updated with momentum 0.1 and the unbiased variance",
            "bn_eps": 1e-5,
        },
    }
    with open(os.path.join(tmp, "meta.json"), "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    shutil.rmtree(out_dir, ignore_errors=True)
    os.rename(tmp, out_dir)
    print(f"wrote {out_dir} (K={k}, M={m}, loss={float(loss.detach()):.6g}, {time.time() - t0:.1f} s)",
          file=sys.stderr)


if __name__ == "__main__":
    main()
