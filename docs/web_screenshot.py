"""Screenshot a page with headless Chromium through the DevTools protocol after a real-time wait
(the Rerun web viewer needs seconds of WebAssembly and software rendering before it draws).

    python docs/web_screenshot.py URL OUT.png SECONDS
"""
import asyncio
import base64
import json
import subprocess
import sys
import time
import urllib.request

import websockets

url, out, wait = sys.argv[1], sys.argv[2], float(sys.argv[3])
chrome = subprocess.Popen(["chromium", "--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                           "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--ignore-gpu-blocklist",
                           "--window-size=1800,1100", "--remote-debugging-port=19222", "about:blank"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
try:
    for _ in range(50):
        try:
            tabs = json.load(urllib.request.urlopen("http://127.0.0.1:19222/json"))
            break
        except OSError:
            time.sleep(0.2)
    ws_url = next(t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page")

    async def main():
        async with websockets.connect(ws_url, max_size=None) as ws:
            n = 0
            async def call(method, **params):
                nonlocal n
                n += 1
                await ws.send(json.dumps({"id": n, "method": method, "params": params}))
                while True:
                    m = json.loads(await ws.recv())
                    if m.get("id") == n:
                        return m.get("result", {})
            await call("Page.enable")
            await call("Page.navigate", url=url)
            await asyncio.sleep(wait)
            r = await call("Page.captureScreenshot", format="png")
            open(out, "wb").write(base64.b64decode(r["data"]))
    asyncio.run(main())
finally:
    chrome.terminate()
    chrome.wait(10)
