"""`rewind profiles list | show ID | delete ID`: the identity profile store."""

from __future__ import annotations

import argparse

from cli.common import CommandError, print_json


def add_parser(sub) -> None:
    p = sub.add_parser("profiles", help="list, show or delete enrolled identity profiles",
                       description="The profile store that `enroll` writes (default: $REWIND_PROFILE_STORE or ./profiles).")
    which = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    for action, help_text in (("list", "every profile: id, name, height, exemplars, created"),
                              ("show", "one profile: id, name, height, exemplars, created and its enrolment "
                                       "summary; with --json the whole profile (rewind.profile/1, its identity prior "
                                       "included)"),
                              ("delete", "remove a profile and everything stored with it")):
        q = which.add_parser(action, help=help_text, description=help_text)
        if action != "list":
            q.add_argument("id", metavar="ID", help="the profile id (a UUID, as `enroll` printed it)")
        q.add_argument("--store", metavar="DIR", help="profile store folder")
        q.add_argument("--json", action="store_true", help="print JSON")
        q.set_defaults(run=run)


def _line(profile) -> dict:
    return {"id": profile.id, "name": profile.name, "height_m": profile.identity.height_m,
            "num_exemplars": profile.identity.num_exemplars, "created": profile.created}


def run(args: argparse.Namespace) -> int:
    from enroll.store import ProfileStore, StoreError

    store = ProfileStore(args.store)
    try:
        if args.action == "list":
            profiles = [_line(p) for p in store.list()]
            if args.json:
                print_json(profiles)
            else:
                for p in profiles:
                    print(f"{p['id']}  {p['height_m']:.2f} m  {p['num_exemplars']:2d} exemplars  "
                          f"{p['created']}  {p['name'] or ''}")
                if not profiles:
                    print(f"no profiles in {store.root}")
        elif args.action == "show":
            profile = store.get(args.id)
            if args.json:
                print_json(profile.to_dict())
            else:
                line = _line(profile)
                for key, value in {**line, **profile.summary}.items():
                    print(f"{key:20s} {value}")
        else:
            store.delete(args.id)
            if args.json:
                print_json({"deleted": args.id})
            else:
                print(f"deleted {args.id}")
    except StoreError as e:
        raise CommandError(str(e)) from None
    return 0
