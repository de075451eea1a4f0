"""The vlm tool bundle: asks a vision-language model about an image, over any OpenAI-compatible
chat-completions endpoint (OpenAI, OpenRouter, vLLM, llama.cpp's server, LM Studio, ...).

Served over gap's stdio-msgpack protocol (gap_stdio.py). Standard library only.

Configuration (environment, read at every call):
  GAP_VLM_BASE_URL   the API root, e.g. http://127.0.0.1:8000/v1 (POSTs go to <root>/chat/completions).
                     Unset: https://api.openai.com/v1 with OPENAI_API_KEY, or
                     https://openrouter.ai/api/v1 with OPENROUTER_API_KEY.
  GAP_VLM_MODEL      the model name. Unset: gpt-4o-mini (OpenAI) / openai/gpt-4o-mini (OpenRouter);
                     required with a custom GAP_VLM_BASE_URL.
  GAP_VLM_API_KEY, OPENAI_API_KEY, OPENROUTER_API_KEY
                     the bearer token (GAP_VLM_API_KEY first; a local server may need none).
  GAP_VLM_TIMEOUT_S  seconds per request (default 60).
"""

import base64
import json
import os
import re
import struct
import urllib.error
import urllib.request
import zlib

import gap_stdio
from gap_stdio import NdArray, ToolFailure

OPENAI_URL = "https://api.openai.com/v1"
OPENROUTER_URL = "https://openrouter.ai/api/v1"
DEFAULT_MODELS = {OPENAI_URL: "gpt-4o-mini", OPENROUTER_URL: "openai/gpt-4o-mini"}
YES_NO_INSTRUCTION = "Answer with one word: yes or no."


def env(name):
    value = os.environ.get(name, "").strip()
    return value or None


def endpoint():
    """(base URL, model, key) from the environment; ToolFailure naming what to set."""
    base = env("GAP_VLM_BASE_URL")
    if base is None:
        if env("OPENAI_API_KEY"):
            base = OPENAI_URL
        elif env("OPENROUTER_API_KEY"):
            base = OPENROUTER_URL
        else:
            raise ToolFailure(
                "no VLM endpoint is configured: set GAP_VLM_BASE_URL (any OpenAI-compatible server, "
                "plus GAP_VLM_MODEL) or an API key (OPENAI_API_KEY or OPENROUTER_API_KEY)"
            )
    base = base.rstrip("/")
    if base.endswith("/chat/completions"):
        base = base[: -len("/chat/completions")]
    if "openrouter.ai" in base:
        key = env("GAP_VLM_API_KEY") or env("OPENROUTER_API_KEY") or env("OPENAI_API_KEY")
    else:
        key = env("GAP_VLM_API_KEY") or env("OPENAI_API_KEY") or env("OPENROUTER_API_KEY")
    model = env("GAP_VLM_MODEL") or DEFAULT_MODELS.get(base)
    if model is None:
        raise ToolFailure(f"GAP_VLM_MODEL is not set: name the model that {base} serves")
    return base, model, key


# --- images -----------------------------------------------------------------------------------


def png_bytes(arr):
    """PNG bytes of a uint8 H×W, H×W×1, H×W×3 or H×W×4 array."""
    if arr.dtype not in ("|u1", "u1", "uint8", "<u1"):
        raise ToolFailure(f"the image must be uint8, got dtype {arr.dtype}")
    shape = arr.shape
    if len(shape) == 2 or (len(shape) == 3 and shape[2] == 1):
        height, width, channels, color = shape[0], shape[1], 1, 0
    elif len(shape) == 3 and shape[2] in (3, 4):
        height, width, channels = shape
        color = 2 if channels == 3 else 6
    else:
        raise ToolFailure(f"the image must be H×W, H×W×3 or H×W×4, got shape {shape}")
    if height == 0 or width == 0:
        raise ToolFailure("the image is empty")
    stride = width * channels
    rows = b"".join(b"\x00" + arr.data[r * stride : (r + 1) * stride] for r in range(height))

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, color, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows, 6)) + chunk(b"IEND", b"")


def image_url(image):
    """A data URL for an image: an n-d array (PNG-encoded), PNG/JPEG bytes, a CameraFrame or
    observation map (its `rgb`), or an http(s)/data URL string."""
    if isinstance(image, dict):
        for key in ("rgb", "image"):
            if key in image:
                return image_url(image[key])
        if "cameras" in image and image["cameras"]:
            return image_url(image["cameras"][0])
        raise ToolFailure("the image map has no 'rgb' (pass a CameraFrame, e.g. {\"$ref\": \"obs.cameras.0\"})")
    if isinstance(image, NdArray):
        return "data:image/png;base64," + base64.b64encode(png_bytes(image)).decode("ascii")
    if isinstance(image, (bytes, bytearray)):
        raw = bytes(image)
        if raw.startswith(b"\x89PNG"):
            mime = "image/png"
        elif raw.startswith(b"\xff\xd8"):
            mime = "image/jpeg"
        else:
            raise ToolFailure("image bytes are neither PNG nor JPEG")
        return f"data:{mime};base64," + base64.b64encode(raw).decode("ascii")
    if isinstance(image, str) and image.startswith(("data:image/", "http://", "https://")):
        return image
    raise ToolFailure(f"cannot use a {type(image).__name__} as an image (pass an H×W×3 uint8 array)")


# --- the chat call ----------------------------------------------------------------------------


def chat(args, prompt, max_tokens):
    base, model, key = endpoint()
    model = args.get("model") or model
    messages = []
    if args.get("system"):
        messages.append({"role": "system", "content": args["system"]})
    messages.append(
        {
            "role": "user",
            "content": [
                {"type": "text", "text": prompt},
                {"type": "image_url", "image_url": {"url": image_url(args.get("image"))}},
            ],
        }
    )
    body = {"model": model, "messages": messages, "max_tokens": int(max_tokens)}
    temperature = args.get("temperature")
    body["temperature"] = 0.0 if temperature is None else float(temperature)
    headers = {"Content-Type": "application/json", "Accept": "application/json"}
    if key:
        headers["Authorization"] = f"Bearer {key}"
    url = base + "/chat/completions"
    request = urllib.request.Request(url, data=json.dumps(body).encode("utf-8"), headers=headers, method="POST")
    timeout = float(env("GAP_VLM_TIMEOUT_S") or 60)
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            reply = json.loads(response.read().decode("utf-8"))
    except urllib.error.HTTPError as e:
        detail = e.read().decode("utf-8", "replace")[:500]
        raise ToolFailure(f"{url} answered HTTP {e.code}: {detail}") from None
    except urllib.error.URLError as e:
        raise ToolFailure(f"cannot reach {url}: {e.reason}") from None
    except (TimeoutError, OSError) as e:
        raise ToolFailure(f"{url}: {e}") from None
    except ValueError as e:
        raise ToolFailure(f"{url} did not answer JSON: {e}") from None
    return model, reply_text(url, reply)


def reply_text(url, reply):
    """The assistant's text of a chat-completions reply."""
    try:
        content = reply["choices"][0]["message"]["content"]
    except (KeyError, IndexError, TypeError):
        error = reply.get("error") if isinstance(reply, dict) else None
        raise ToolFailure(f"{url}: no choices[0].message.content in the reply{f' ({error})' if error else ''}") from None
    if isinstance(content, list):  # content parts
        content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
    if not isinstance(content, str):
        raise ToolFailure(f"{url}: the reply content is not text")
    return content.strip()


YES_WORDS = {"yes", "y", "yeah", "yep", "yup", "true", "correct", "affirmative"}
NO_WORDS = {"no", "n", "nope", "nah", "false", "incorrect", "negative", "not"}


def parse_yes_no(text):
    """True for yes, False for no, None when the text says neither (or both, undecided)."""
    words = re.findall(r"[a-z]+", text.lower())
    if not words:
        return None
    if words[0] in YES_WORDS:
        return True
    if words[0] in NO_WORDS:
        return False
    said_yes = "yes" in words
    said_no = "no" in words
    if said_yes != said_no:
        return said_yes
    return None


# --- tools ------------------------------------------------------------------------------------


def query(args):
    prompt = args.get("prompt")
    if not isinstance(prompt, str) or not prompt.strip():
        raise ToolFailure("parameter 'prompt' must be a non-empty string")
    model, text = chat(args, prompt, args.get("max_tokens") or 512)
    return {"text": text, "model": model}


def query_yes_no(args):
    question = args.get("question")
    if not isinstance(question, str) or not question.strip():
        raise ToolFailure("parameter 'question' must be a non-empty string")
    model, text = chat(args, f"{question.strip()}\n{YES_NO_INSTRUCTION}", args.get("max_tokens") or 16)
    answer = parse_yes_no(text)
    if answer is None:
        raise ToolFailure(f"the model's reply is neither yes nor no: {text[:200]!r}", "ValidationFailed")
    return {"answer": answer, "verdict": "yes" if answer else "no", "text": text, "model": model}


IMAGE = {"description": "H×W×3 uint8 array, a CameraFrame (its rgb), PNG/JPEG bytes or an image URL"}
COMMON = {
    "image": IMAGE,
    "model": {"type": ["string", "null"], "default": None, "description": "overrides GAP_VLM_MODEL"},
    "system": {"type": ["string", "null"], "default": None, "description": "a system prompt"},
    "temperature": {"type": "number", "default": 0.0},
}

TOOLS = [
    {
        "name": "query",
        "description": "Asks a vision-language model about an image; returns {text, model}. The endpoint comes "
        "from GAP_VLM_BASE_URL / GAP_VLM_MODEL / OPENAI_API_KEY / OPENROUTER_API_KEY; ToolError when none is set",
        "input_schema": {
            "type": "object",
            "properties": {
                **COMMON,
                "prompt": {"type": "string"},
                "max_tokens": {"type": "integer", "default": 512},
            },
            "required": ["image", "prompt"],
            "additionalProperties": False,
        },
        "tags": ["perception", "vlm"],
    },
    {
        "name": "query_yes_no",
        "description": "Asks a vision-language model a yes/no question about an image; returns {answer: bool, "
        "verdict: 'yes'|'no', text, model} (route on verdict). ValidationFailed when the reply is neither",
        "input_schema": {
            "type": "object",
            "properties": {
                **COMMON,
                "question": {"type": "string"},
                "max_tokens": {"type": "integer", "default": 16},
            },
            "required": ["image", "question"],
            "additionalProperties": False,
        },
        "tags": ["perception", "vlm"],
    },
]


if __name__ == "__main__":
    gap_stdio.serve(TOOLS, {"query": query, "query_yes_no": query_yes_no})
