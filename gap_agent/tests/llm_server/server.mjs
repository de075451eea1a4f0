// An OpenAI-compatible chat-completions server on loopback over node-llama-cpp, for the
// provider tests of gap_agent (a real HTTP endpoint running a real model on the CPU).
//
// usage: node server.mjs --model PATH [--port 0] [--threads 1] [--context 8192] [--log FILE]
//                        [--repeat-penalty P] [--dry-penalty S]
// Prints "listening http://127.0.0.1:<port>/v1" on stdout once the model is loaded.
// Routes: GET /v1/models, POST /v1/chat/completions.
// - response_format {"type": "json_object"}: llama.cpp's JSON grammar;
//   {"type": "json_schema", "json_schema": {"name", "schema", "strict"}}: a grammar made from the
//   schema by llama.createGrammarForJsonSchema (node-llama-cpp's subset of JSON Schema: type,
//   properties, additionalProperties, min/maxProperties, items, prefixItems, min/maxItems,
//   min/maxLength, enum, const, oneOf, $defs/$ref; anyOf is read as oneOf). A schema using
//   another keyword is refused with 400, as a server without that keyword would.
// - "stream": true answers with server-sent events: one chat.completion.chunk per text chunk
//   of node-llama-cpp's onTextChunk, a last chunk with finish_reason, a usage chunk when
//   stream_options.include_usage is set, then "data: [DONE]".
// --repeat-penalty (node-llama-cpp's repeatPenalty.penalty over the last 64 tokens) and
// --dry-penalty (its DRY "don't repeat yourself" strength, 0.8 recommended) are sampling settings
// of the server, like llama-server's flags of the same names; both are off by default. A small
// model decoding greedily falls into loops ("0.0.0.0..." in an unbounded object key) without them.
// Every request body is appended to --log as one JSON line (for the tests to inspect).
// Requests are served one at a time (one context sequence).

import fs from "node:fs";
import http from "node:http";
import path from "node:path";
import { getLlama, LlamaChatSession } from "node-llama-cpp";

function arg(name, fallback) {
    const i = process.argv.indexOf(`--${name}`);
    return i >= 0 && i + 1 < process.argv.length ? process.argv[i + 1] : fallback;
}

const modelPath = arg("model");
if (!modelPath) {
    console.error("usage: node server.mjs --model PATH [--port 0] [--threads 1] [--context 8192] [--log FILE] [--repeat-penalty P] [--dry-penalty S]");
    process.exit(2);
}
// One thread by default: llama.cpp's threads spin-wait for each other, so on a busy machine a
// second one slows generation down (7x measured on 2 cores under load) instead of speeding it up.
const threads = Number(arg("threads", "1"));
const logFile = arg("log");
const modelName = path.basename(modelPath, ".gguf");
const repeatPenalty = Number(arg("repeat-penalty", "1"));
const dryPenalty = Number(arg("dry-penalty", "0"));
const penalties = {
    ...(repeatPenalty > 1 ? { repeatPenalty: { penalty: repeatPenalty, lastTokens: 64, penalizeNewLine: false } } : {}),
    ...(dryPenalty > 0 ? { dryRepeatPenalty: { strength: dryPenalty } } : {}),
};

const llama = await getLlama({ gpu: false, build: "never", logLevel: "error" });
const model = await llama.loadModel({ modelPath });
const context = await model.createContext({ contextSize: { max: Number(arg("context", "8192")) }, threads });
const sequence = context.getSequence();
const jsonGrammar = await llama.getGrammarFor("json");
const schemaGrammars = new Map();

let queue = Promise.resolve();
function serially(task) {
    const run = queue.then(task, task);
    queue = run.catch(() => {});
    return run;
}

function send(res, status, body) {
    const text = JSON.stringify(body);
    res.writeHead(status, { "Content-Type": "application/json", "Content-Length": Buffer.byteLength(text) });
    res.end(text);
}

function badRequest(message) {
    return Object.assign(new Error(message), { status: 400 });
}

function history(messages) {
    const items = [];
    for (const m of messages) {
        const text = typeof m.content === "string" ? m.content : JSON.stringify(m.content);
        if (m.role === "system") items.push({ type: "system", text });
        else if (m.role === "assistant") items.push({ type: "model", response: [text] });
        else items.push({ type: "user", text });
    }
    return items;
}

// The keywords node-llama-cpp's JSON-schema grammar honours (plus annotations it may ignore).
const KEYWORDS = new Set([
    "type", "properties", "additionalProperties", "required", "minProperties", "maxProperties", "items",
    "prefixItems", "minItems", "maxItems", "minLength", "maxLength", "format", "enum", "const", "oneOf",
    "anyOf", "$defs", "$ref", "description", "title",
]);

// The schema in node-llama-cpp's dialect: anyOf → oneOf, annotations dropped; refuses unknown keywords.
function dialect(schema, at = "") {
    if (Array.isArray(schema)) return schema.map((s, i) => dialect(s, `${at}/${i}`));
    if (schema === null || typeof schema !== "object") return schema;
    const out = {};
    for (const [key, value] of Object.entries(schema)) {
        if (!KEYWORDS.has(key)) throw badRequest(`json_schema: unsupported keyword \`${key}\` at ${at || "/"}`);
        if (key === "title" || key === "required") continue;
        const name = key === "anyOf" ? "oneOf" : key;
        const nested = ["properties", "$defs"].includes(key)
            ? Object.fromEntries(Object.entries(value).map(([k, v]) => [k, dialect(v, `${at}/${key}/${k}`)]))
            : dialect(value, `${at}/${key}`);
        out[name] = nested;
    }
    return out;
}

async function grammarFor(format) {
    if (!format || format.type === "text") return undefined;
    if (format.type === "json_object") return jsonGrammar;
    if (format.type !== "json_schema") throw badRequest(`response_format.type \`${format.type}\` is not supported`);
    const schema = format.json_schema && format.json_schema.schema;
    if (!schema || typeof schema !== "object") throw badRequest("response_format.json_schema.schema must be an object");
    const key = JSON.stringify(schema);
    if (!schemaGrammars.has(key)) schemaGrammars.set(key, await llama.createGrammarForJsonSchema(dialect(schema)));
    return schemaGrammars.get(key);
}

// Runs one completion; `onText` receives the text chunks as they are generated.
async function complete(body, onText) {
    const messages = Array.isArray(body.messages) ? body.messages : [];
    const last = messages[messages.length - 1];
    if (!last || last.role !== "user") throw badRequest("the last message must be from the user");
    const grammar = await grammarFor(body.response_format);
    const session = new LlamaChatSession({ contextSequence: sequence, autoDisposeSequence: false });
    try {
        session.setChatHistory(history(messages.slice(0, -1)));
        const meter = sequence.tokenMeter;
        const [inBefore, outBefore] = [meter.usedInputTokens, meter.usedOutputTokens];
        const answer = await session.promptWithMeta(String(last.content), {
            maxTokens: Number(body.max_tokens) || 512,
            temperature: Number(body.temperature) || 0,
            ...penalties,
            ...(grammar ? { grammar } : {}),
            ...(onText ? { onTextChunk: onText } : {}),
        });
        const prompt = meter.usedInputTokens - inBefore;
        const completion = meter.usedOutputTokens - outBefore;
        return {
            text: answer.responseText,
            finish: answer.stopReason === "maxTokens" ? "length" : "stop",
            usage: { prompt_tokens: prompt, completion_tokens: completion, total_tokens: prompt + completion },
        };
    } finally {
        session.dispose({ disposeSequence: false });
        await sequence.clearHistory();
    }
}

function completion(result) {
    return {
        id: `chatcmpl-${Date.now()}`,
        object: "chat.completion",
        created: Math.floor(Date.now() / 1000),
        model: modelName,
        choices: [{ index: 0, message: { role: "assistant", content: result.text }, finish_reason: result.finish }],
        usage: result.usage,
    };
}

// Answers `body` as server-sent events; errors before the first chunk are plain JSON errors.
function stream(res, body) {
    const id = `chatcmpl-${Date.now()}`;
    const chunk = (choices, extra = {}) =>
        `data: ${JSON.stringify({ id, object: "chat.completion.chunk", created: Math.floor(Date.now() / 1000), model: modelName, choices, ...extra })}\n\n`;
    let started = false;
    const start = () => {
        if (started) return;
        started = true;
        res.writeHead(200, { "Content-Type": "text/event-stream", "Cache-Control": "no-cache" });
        res.write(chunk([{ index: 0, delta: { role: "assistant", content: "" }, finish_reason: null }]));
    };
    const onText = (text) => {
        start();
        res.write(chunk([{ index: 0, delta: { content: text }, finish_reason: null }]));
    };
    serially(() => complete(body, onText)).then(
        (result) => {
            start();
            res.write(chunk([{ index: 0, delta: {}, finish_reason: result.finish }]));
            if (body.stream_options && body.stream_options.include_usage) res.write(chunk([], { usage: result.usage }));
            res.end("data: [DONE]\n\n");
        },
        (e) => {
            if (!started) return send(res, e.status || 400, { error: { message: String(e.message || e) } });
            res.end(`data: ${JSON.stringify({ error: { message: String(e.message || e) } })}\n\n`);
        },
    );
}

const server = http.createServer((req, res) => {
    if (req.method === "GET" && req.url === "/v1/models") {
        return send(res, 200, { object: "list", data: [{ id: modelName, object: "model" }] });
    }
    if (req.method !== "POST" || req.url !== "/v1/chat/completions") {
        return send(res, 404, { error: { message: `no route ${req.method} ${req.url}` } });
    }
    let raw = "";
    req.on("data", (chunk) => (raw += chunk));
    req.on("end", () => {
        let body;
        try {
            body = JSON.parse(raw);
        } catch (e) {
            return send(res, 400, { error: { message: `the body is not JSON: ${e.message}` } });
        }
        if (logFile) fs.appendFileSync(logFile, JSON.stringify(body) + "\n");
        if (body.stream) return stream(res, body);
        serially(() => complete(body)).then(
            (result) => send(res, 200, completion(result)),
            (e) => send(res, e.status || 400, { error: { message: String(e.message || e) } }),
        );
    });
});

server.listen(Number(arg("port", "0")), "127.0.0.1", () => {
    console.log(`listening http://127.0.0.1:${server.address().port}/v1`);
});
