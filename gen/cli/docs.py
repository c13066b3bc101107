"""`hybridgen docs`: the documentation that ships with the package, so that a help text can name
a topic (`hybridgen docs arm-file`) that exists wherever hybridgen is installed."""

from __future__ import annotations

import sys

from ..base.resources import doc_topics, docs_dir


def _docs(args) -> int:
    topics = doc_topics()
    if args.topic is None:
        print(f"hybridgen: the documentation is in {docs_dir()}/; hybridgen docs TOPIC prints one:")
        width = max(len(t) for t in topics)
        for topic, path in topics.items():
            title = path.read_text().partition("\n")[0].lstrip("# ").strip()
            print(f"  {topic:<{width}}  {title}")
        return 0
    sys.stdout.write(topics[args.topic].read_text())
    return 0


def register(commands) -> None:
    """docs."""
    p = commands.add_parser(
        "docs", help="list the documentation shipped with hybridgen, or print one topic (Markdown)"
    )
    p.add_argument(
        "topic", nargs="?", choices=list(doc_topics()), help="the topic to print [default: list them]"
    )
    p.set_defaults(run=_docs)
