"""PyTorch reference data for darts' feature-line regressor (`src/nets/regress`).

Two small networks are built with seeded weights and darts' tensor names, and saved as darts
weights files (safetensors with the configuration as JSON under `darts.regress.config`):

* `basic`: a 3x3-stem ResNet of basic blocks (3 stages), 4 line slots, 2 crease regression blocks
  of 2 GResNet blocks each, with the GCN-guided STM.
* `bottleneck`: a 7x7-stem ResNet with max pool and bottleneck blocks (ResNet-50's layout, tiny
  widths), 1 crease regression block without the GCN-guided STM (a graph convolution to 3 values).

Every layer that darts zero-initializes (the STMs' last layers) is random here, so that the outputs
test them. Batch norms have random running statistics and affines; everything runs in eval mode.

Conventions (also in meta.json):
* ResNet in torchvision's layout and names; the stride on the first block of every stage after the
  first, on the 3x3 convolution; 1x1 projection (`downsample.0/1`) when the shape changes.
* Linear layers are stored as kernel-1 Conv1d weights `[out, in, 1]` and applied as F.linear.
* Graph convolution: y = x @ w0 + A (x @ w1) + bias, A the 0/1 adjacency of each line's cycle
  (closed) or path (open); GResBlock y = (x + relu(G2(relu(G1 x)))) / 2.
* Image-guided STM of slot s on the deepest map X: fc2(relu(fc1(flatten(relu(conv2(relu(conv1 X)))))))
  with conv1/conv2 3x3, stride 2, padding 1, with bias; one translation per image, added to every
  vertex of the line (Eq. 1).
* GCN-guided STM: fc3(relu(fc2(relu(fc1 z)))) per vertex.
* Projection: x_c = R p + t (OpenCV), z clamped at 1e-6, (u, v) = (fx x/z + cx, fy y/z + cy) in
  pixels; pooling: grid_sample(map, 2 (u + 1/2) / W - 1, 2 (v + 1/2) / H - 1, bilinear, zeros,
  align_corners=False); Z = [xyz, samples of every map] (Eq. 2).
* Crease regression block k: z_k = Z(P) for k = 0, cat(Z(P), h_{k-1}) after; h = relu(G_in z_k),
  GResBlocks; P <- P + translation (GCN-guided STM of each line's slot, or G_coords(h)).
* Gradients (basic network): `pool_grad` = d sum(pool(points) * pool_weights) / d points, and
  `grad.<name>` = d loss / d parameter for loss = sum over logits, stm, block.0, block.1 of
  sum(output * loss.<output>) (eval mode); unused slots' parameters have zero gradients.
* The reference is computed in float64 from the float32 weights and inputs and saved as float32.

Usage: python regress_oracle.py --out DIR [--seed 0]
"""
import argparse
import json
import math
import os
import shutil
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F
from safetensors.torch import save_file

CONFIG_KEY = "darts.regress.config"
BATCH = 2
HEIGHT, WIDTH = 48, 64

CONFIGS = {
    "basic": {
        "height": HEIGHT, "width": WIDTH, "channels": 3,
        "backbone": {"block": "basic", "stem": 8, "stem_kernel": 3, "stem_pool": False,
                     "widths": [8, 12, 16], "depths": [1, 2, 1]},
        "categories": 9, "slots": 4, "stm_channels": 4, "stm_hidden": 8, "hidden": 12,
        "gres_blocks": 2, "crbs": 2, "gcn_stm": True,
    },
    "bottleneck": {
        "height": HEIGHT, "width": WIDTH, "channels": 3,
        "backbone": {"block": "bottleneck", "stem": 8, "stem_kernel": 7, "stem_pool": True,
                     "widths": [4, 6, 8], "depths": [1, 1, 2]},
        "categories": 9, "slots": 4, "stm_channels": 4, "stm_hidden": 8, "hidden": 12,
        "gres_blocks": 1, "crbs": 1, "gcn_stm": False,
    },
}

# (slot, closed, points): a loop of 7, an open polyline of 5, a loop of 6 partly outside the image.
def make_lines(gen):
    lines = []
    for slot, closed, n, radius, height in ((0, True, 7, 0.5, 0.3), (2, False, 5, 0.4, -0.2),
                                             (3, True, 6, 2.2, 0.0)):
        t = torch.arange(n, dtype=torch.float64) * (2 * math.pi / n if closed else 0.6)
        pts = torch.stack([radius * torch.cos(t), height + 0.05 * torch.randn(n, generator=gen,
                                                                                dtype=torch.float64),
                           radius * torch.sin(t)], 1)
        lines.append({"slot": slot, "closed": closed, "points": pts.float().double().tolist()})
    return lines


def adjacency(lines):
    n = sum(len(l["points"]) for l in lines)
    a = torch.zeros(n, n, dtype=torch.float64)
    start = 0
    for l in lines:
        k = len(l["points"])
        for i in range(k - 1):
            a[start + i, start + i + 1] = a[start + i + 1, start + i] = 1.0
        if l["closed"]:
            a[start, start + k - 1] = a[start + k - 1, start] = 1.0
        start += k
    return a


def look_at(eye, target, f, gen):
    """An OpenCV camera (x right, y down, z forward) at `eye` looking at `target`, world Y up."""
    eye, target = torch.tensor(eye, dtype=torch.float64), torch.tensor(target, dtype=torch.float64)
    z = target - eye
    z = z / z.norm()
    up = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
    x = torch.linalg.cross(z, up)
    x = x / x.norm()
    y = torch.linalg.cross(z, x)
    r = torch.stack([x, y, z])
    t = -r @ eye
    m = torch.eye(4, dtype=torch.float64)
    m[:3, :3], m[:3, 3] = r, t
    cx = (WIDTH - 1) / 2 + float(torch.randn(1, generator=gen))
    cy = (HEIGHT - 1) / 2 + float(torch.randn(1, generator=gen))
    return {"fx": f, "fy": f * 1.05, "cx": cx, "cy": cy, "width": WIDTH, "height": HEIGHT,
            "world_to_camera": m.tolist()}


# ------------------------------------------------------------------------------------ layers


def linear(conv, x):
    return F.linear(x, conv.weight.squeeze(-1), conv.bias)


def add_downsample(block, cin, out, stride):
    """torchvision's 1x1 projection of a block's input, when the block changes its shape."""
    if stride != 1 or cin != out:
        block.downsample = nn.Sequential(nn.Conv2d(cin, out, 1, stride, bias=False),
                                         nn.BatchNorm2d(out))


def residual(block, x, y):
    """relu(y + the block's input, projected when it has a downsample)."""
    return F.relu(y + (block.downsample(x) if hasattr(block, "downsample") else x))


class BasicBlock(nn.Module):
    def __init__(self, cin, width, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, width, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        add_downsample(self, cin, width, stride)

    def forward(self, x):
        return residual(self, x, self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x))))))


class Bottleneck(nn.Module):
    def __init__(self, cin, width, stride):
        super().__init__()
        out = 4 * width
        self.conv1 = nn.Conv2d(cin, width, 1, 1, 0, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, out, 1, 1, 0, bias=False)
        self.bn3 = nn.BatchNorm2d(out)
        add_downsample(self, cin, out, stride)

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        y = F.relu(self.bn2(self.conv2(y)))
        return residual(self, x, self.bn3(self.conv3(y)))


class Backbone(nn.Module):
    def __init__(self, c, channels):
        super().__init__()
        k = c["stem_kernel"]
        self.conv1 = nn.Conv2d(channels, c["stem"], k, 2, k // 2, bias=False)
        self.bn1 = nn.BatchNorm2d(c["stem"])
        self.pool = c["stem_pool"]
        block = BasicBlock if c["block"] == "basic" else Bottleneck
        expansion = 1 if c["block"] == "basic" else 4
        cin = c["stem"]
        for i, (w, d) in enumerate(zip(c["widths"], c["depths"])):
            blocks = []
            for j in range(d):
                blocks.append(block(cin, w, 2 if i > 0 and j == 0 else 1))
                cin = w * expansion
            setattr(self, f"layer{i + 1}", nn.Sequential(*blocks))
        self.stages = len(c["widths"])

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        if self.pool:
            y = F.max_pool2d(y, 3, 2, 1)
        maps = []
        for i in range(self.stages):
            y = getattr(self, f"layer{i + 1}")(y)
            maps.append(y)
        return maps


class GConv(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.w0 = nn.Parameter(torch.empty(cin, cout))
        self.w1 = nn.Parameter(torch.empty(cin, cout))
        self.bias = nn.Parameter(torch.empty(cout))

    def forward(self, x, adj):
        return x @ self.w0 + adj @ (x @ self.w1) + self.bias


class GResBlock(nn.Module):
    def __init__(self, h):
        super().__init__()
        self.conv1 = GConv(h, h)
        self.conv2 = GConv(h, h)

    def forward(self, x, adj):
        return (x + F.relu(self.conv2(F.relu(self.conv1(x, adj)), adj))) * 0.5


class ImageStm(nn.Module):
    def __init__(self, cin, last_map, channels, hidden):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, channels, 3, 2, 1)
        self.conv2 = nn.Conv2d(channels, channels, 3, 2, 1)
        side = lambda n: math.ceil(math.ceil(n / 2) / 2)
        self.fc1 = nn.Conv1d(channels * side(last_map[0]) * side(last_map[1]), hidden, 1)
        self.fc2 = nn.Conv1d(hidden, 3, 1)

    def forward(self, x):
        y = F.relu(self.conv2(F.relu(self.conv1(x)))).flatten(1)
        return linear(self.fc2, F.relu(linear(self.fc1, y)))


class GcnStm(nn.Module):
    def __init__(self, cin, hidden):
        super().__init__()
        self.fc1 = nn.Conv1d(cin, hidden, 1)
        self.fc2 = nn.Conv1d(hidden, hidden, 1)
        self.fc3 = nn.Conv1d(hidden, 3, 1)

    def forward(self, z):
        return linear(self.fc3, F.relu(linear(self.fc2, F.relu(linear(self.fc1, z)))))


class Crb(nn.Module):
    def __init__(self, cin, c):
        super().__init__()
        self.input = GConv(cin, c["hidden"])
        self.blocks = nn.ModuleList([GResBlock(c["hidden"]) for _ in range(c["gres_blocks"])])
        if c["gcn_stm"]:
            self.stm = nn.ModuleList([GcnStm(c["hidden"], c["stm_hidden"]) for _ in range(c["slots"])])
        else:
            self.coords = GConv(c["hidden"], 3)

    def forward(self, z, adj, spans):
        h = F.relu(self.input(z, adj))
        for b in self.blocks:
            h = b(h, adj)
        if hasattr(self, "stm"):
            t = torch.cat([self.stm[slot](h[:, a:b]) for slot, a, b in spans], 1)
        else:
            t = self.coords(h, adj)
        return h, t


def project(points, cams):
    """points [B,N,3], cams: dict of f64 tensors R [B,3,3], t [B,3], f [B,2], c [B,2]."""
    xc = points @ cams["R"].transpose(1, 2) + cams["t"].unsqueeze(1)
    z = xc[..., 2:3].clamp_min(1e-6)
    return xc[..., :2] / z * cams["f"].unsqueeze(1) + cams["c"].unsqueeze(1)


def sample(fmap, uv):
    """fmap [B,C,h,w], uv [B,N,2] image pixels -> [B,N,C] (grid_sample, align_corners=False)."""
    scale = torch.tensor([WIDTH, HEIGHT], dtype=uv.dtype)
    grid = (2 * (uv + 0.5) / scale - 1).unsqueeze(2)  # [B,N,1,2]
    s = F.grid_sample(fmap, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return s[..., 0].transpose(1, 2)


def pool(points, cams, maps):
    uv = project(points, cams)
    return torch.cat([points] + [sample(m, uv) for m in maps], -1)


class Regress(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        bb = c["backbone"]
        self.backbone = Backbone(bb, c["channels"])
        expansion = 1 if bb["block"] == "basic" else 4
        chans = [w * expansion for w in bb["widths"]]
        total = (4 if bb["stem_pool"] else 2) << (len(chans) - 1)
        last_map = (c["height"] // total, c["width"] // total)
        self.classifier = nn.Conv1d(chans[-1], c["categories"], 1)
        self.stm = nn.ModuleList([ImageStm(chans[-1], last_map, c["stm_channels"], c["stm_hidden"])
                                  for _ in range(c["slots"])])
        pooled = 3 + sum(chans)
        self.crb = nn.ModuleList([Crb(pooled if k == 0 else pooled + c["hidden"], c)
                                  for k in range(c["crbs"])])

    def forward(self, images, cams, template, adj, spans):
        maps = self.backbone(images)
        deep = maps[-1]
        logits = linear(self.classifier, deep.mean((2, 3)))
        b = images.shape[0]
        moved, shifts = [], []
        for slot, a, e in spans:
            t = self.stm[slot](deep)
            moved.append(template[a:e].unsqueeze(0) + t.unsqueeze(1))
            shifts.append(t.unsqueeze(1))
        points = torch.cat(moved, 1).expand(b, -1, -1)
        out = {f"features.{i}": m for i, m in enumerate(maps)}
        out.update({"logits": logits, "line_translations": torch.cat(shifts, 1), "stm": points})
        hidden = None
        for k, crb in enumerate(self.crb):
            z = pool(points, cams, maps)
            if hidden is not None:
                z = torch.cat([z, hidden], -1)
            hidden, t = crb(z, adj, spans)
            points = points + t
            out[f"block.{k}"] = points
        return out


def randomize(model, gen):
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith(".w0") or name.endswith(".w1"):
                bound = math.sqrt(6.0 / sum(p.shape))
                p.copy_((torch.rand(p.shape, generator=gen) * 2 - 1) * bound)
            elif isinstance(p, torch.Tensor) and p.dim() == 1 and ".bias" in name and ".w" not in name:
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))
            else:
                fan_in = p[0].numel() if p.dim() > 1 else p.numel()
                bound = 1 / math.sqrt(fan_in)
                p.copy_((torch.rand(p.shape, generator=gen) * 2 - 1) * bound)
        for mod in model.modules():
            if isinstance(mod, nn.BatchNorm2d):
                mod.running_mean.copy_(0.1 * torch.randn(mod.running_mean.shape, generator=gen))
                mod.running_var.copy_(0.5 + torch.rand(mod.running_var.shape, generator=gen))
                mod.weight.copy_(1 + 0.1 * torch.randn(mod.weight.shape, generator=gen))
                mod.bias.copy_(0.1 * torch.randn(mod.bias.shape, generator=gen))


def f32(tensors):
    return {k: v.detach().float().contiguous() for k, v in tensors.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="output directory (written as OUT.tmp, then renamed)")
    ap.add_argument("--seed", type=int, default=0, help="seed of weights and inputs")
    args = ap.parse_args()
    t0 = time.time()
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)

    lines = make_lines(gen)
    spans, start = [], 0
    for l in lines:
        spans.append((l["slot"], start, start + len(l["points"])))
        start += len(l["points"])
    n = start
    template = torch.tensor([p for l in lines for p in l["points"]], dtype=torch.float64)
    adj = adjacency(lines)
    cameras = [look_at([0.3, 0.8, -3.0], [0.0, 0.1, 0.0], 58.0, gen),
               look_at([-2.5, 0.2, 1.8], [0.05, 0.0, 0.0], 64.0, gen)]
    cams = {"R": torch.tensor([[r[:3] for r in c["world_to_camera"][:3]] for c in cameras],
                              dtype=torch.float64),
            "t": torch.tensor([[r[3] for r in c["world_to_camera"][:3]] for c in cameras],
                              dtype=torch.float64),
            "f": torch.tensor([[c["fx"], c["fy"]] for c in cameras], dtype=torch.float64),
            "c": torch.tensor([[c["cx"], c["cy"]] for c in cameras], dtype=torch.float64)}
    # The network sees float32 cameras: round them the same way here.
    cams = {k: v.float().double() for k, v in cams.items()}

    images = torch.rand(BATCH, 3, HEIGHT, WIDTH, generator=gen)
    inputs = {"images": images, "template": template.float()}
    outputs = {}
    meta = {"seed": args.seed, "torch": torch.__version__, "batch": BATCH, "vertices": n,
            "spans": spans, "configs": CONFIGS}

    out_dir = os.path.abspath(args.out)
    tmp = out_dir + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    for name, config in CONFIGS.items():
        model = Regress(config)
        randomize(model, gen)
        state = {k: v for k, v in model.state_dict().items() if not k.endswith("num_batches_tracked")}
        save_file(f32(state), os.path.join(tmp, f"{name}.safetensors"),
                  metadata={CONFIG_KEY: json.dumps(config)})
        m64 = model.double().eval()
        with torch.no_grad():
            full = m64(images.double(), cams, template, adj, spans)
            outputs.update({f"{name}.{k}": v for k, v in full.items()})
            if name != "basic":
                continue
            # Layer-level references on random inputs.
            h = config["hidden"]
            x = torch.randn(BATCH, n, h, generator=gen, dtype=torch.float64).float().double()
            deep = torch.rand(BATCH, 16, HEIGHT // 8, WIDTH // 8, generator=gen,
                              dtype=torch.float64).float().double()
            maps = [torch.randn(BATCH, c, HEIGHT // s, WIDTH // s, generator=gen,
                                dtype=torch.float64).float().double()
                    for c, s in ((3, 2), (5, 4), (2, 8))]
            pts = (template.unsqueeze(0).repeat(BATCH, 1, 1)
                   + 0.1 * torch.randn(BATCH, n, 3, generator=gen, dtype=torch.float64)).float().double()
            inputs.update({"hidden": x, "deep": deep, "points": pts})
            inputs.update({f"map.{i}": m for i, m in enumerate(maps)})
            crb = m64.crb[0]
            outputs["gconv"] = crb.blocks[0].conv1(x, adj)
            outputs["gresblock"] = crb.blocks[0](x, adj)
            outputs["gcn_stm"] = crb.stm[2](x)
            outputs["image_stm"] = m64.stm[3](deep)
            outputs["uv"] = project(pts, cams)
            outputs["pool"] = pool(pts, cams, maps)
        if name != "basic":
            continue
        # Gradients: of the pooled features with respect to the vertex positions, and of a whole
        # forward pass with respect to every parameter, for the loss sum(output * weights).
        pw = torch.randn(BATCH, n, 3 + 10, generator=gen, dtype=torch.float64).float().double()
        pts_g = pts.clone().requires_grad_(True)
        (pool(pts_g, cams, maps) * pw).sum().backward()
        outputs["pool_grad"] = pts_g.grad
        inputs["pool_weights"] = pw
        weights = {k: torch.randn(full[k].shape, generator=gen, dtype=torch.float64).float().double()
                   for k in ("logits", "stm", "block.0", "block.1")}
        m64.zero_grad()
        full = m64(images.double(), cams, template, adj, spans)
        loss = sum((full[k] * w).sum() for k, w in weights.items())
        loss.backward()
        inputs.update({f"loss.{k}": w for k, w in weights.items()})
        outputs["loss"] = loss.detach().view(1)
        for pname, p in m64.named_parameters():
            outputs[f"grad.{pname}"] = p.grad if p.grad is not None else torch.zeros_like(p)
    save_file(f32(inputs), os.path.join(tmp, "inputs.safetensors"))
    save_file(f32(outputs), os.path.join(tmp, "outputs.safetensors"))
    with open(os.path.join(tmp, "lines.json"), "w") as f:
        json.dump(lines, f)
        f.write("\n")
    with open(os.path.join(tmp, "cameras.json"), "w") as f:
        json.dump(cameras, f, indent=1)
        f.write("\n")
    with open(os.path.join(tmp, "meta.json"), "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    shutil.rmtree(out_dir, ignore_errors=True)
    os.rename(tmp, out_dir)
    print(f"wrote {out_dir} (N={n}, {time.time() - t0:.1f} s)", file=sys.stderr)


if __name__ == "__main__":
    main()
